"""Base class of the least-squares terms, and what a term sees when it is built.

A term owns a block of residual rows ``r(x)`` and the fixed sparsity of its Jacobian. The
unknowns ``x`` are laid out as ``[V.ravel(), N.ravel()]``: vertex ``v``, axis ``a`` is column
``3 v + a``; normal slot ``s`` (see :class:`Layout`) is column ``3 n + 3 s + a``.

A term class that is registered in :data:`checker_cad.solve.registry.TERMS` also declares how
:func:`checker_cad.solve.optimize` drives it: its ``key``, the keyword of its weight and its
default, its figure (the figure of merit the report and the stopping test use), the keyword
and default of its tolerance, its further options, and the class methods :meth:`Term.build`
(the term instances for a :class:`TermContext`) and :meth:`Term.figure_value`.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar

import numpy as np

from checker_cad.solve.residuals.stars import Stars, WhiteQuads, regular_stars

__all__ = ["Layout", "Term", "TermContext", "vertex_cols", "hinge_values"]

#: ``projector(P (k, 3)) -> (foot (k, 3), normal (k, 3))``
Projector = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Layout:
    """Layout of the unknowns.

    Attributes
    ----------
    n_vertices : int
    normal_vertex : (q,) int64
        Control vertex of each normal unknown (white faces with planarity).
    """

    n_vertices: int
    normal_vertex: np.ndarray

    @property
    def n_normals(self) -> int:
        return int(self.normal_vertex.shape[0])

    @property
    def n_vars(self) -> int:
        return 3 * (self.n_vertices + self.n_normals)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``x (n_vars,)`` -> ``(V (n,3), N (q,3))`` views."""
        n3 = 3 * self.n_vertices
        return x[:n3].reshape(-1, 3), x[n3:].reshape(-1, 3)


@dataclass
class TermContext:
    """The input of :meth:`Term.build`: the control mesh in the solver's units and the options.

    :func:`checker_cad.solve.optimize` fills it in two passes: the fields below first, then
    every registered term's :meth:`Term.prepare` (the planar term sets the white faces and
    their normal unknowns there), then every enabled term's :meth:`Term.build`.

    Attributes
    ----------
    F : (m, 4) int64
    X0 : (n, 3) float64
        The input, scaled to mean edge length 1 about its centroid.
    scale : float
    center : (3,) float64
        ``X0 = (V - center) / scale``.
    used : (n,) bool
        Vertices of at least one quad.
    fixed : (n,) bool
        Vertices that do not move (``fixed`` and the boundary mode).
    boundary : {"free", "slide", "fixed"}
    boundary_edges : (b, 2) int64
    boundary_mask : (n,) bool
    projector : callable or None
        The reference surface, ``P (k, 3) -> (foot, normal)`` in the input's units.
    options : dict
        Every option of the registered terms by keyword (defaults filled in).
    weights : dict of str to float
        The weight of every registered term by key.
    white : WhiteQuads or None
        The 4-corner white faces with a normal unknown (planar term).
    target_ratio : (m,) float64 or None
        Target diagonal ratio per quad (ratio term).
    state : dict
        Room for what further terms compute in :meth:`Term.prepare`.
    """

    F: np.ndarray
    X0: np.ndarray
    scale: float
    center: np.ndarray
    used: np.ndarray
    fixed: np.ndarray
    boundary: str
    boundary_edges: np.ndarray
    boundary_mask: np.ndarray
    projector: Projector | None
    options: dict[str, Any]
    weights: dict[str, float]
    white: WhiteQuads | None = None
    target_ratio: np.ndarray | None = None
    state: dict[str, Any] = field(default_factory=dict)
    _stars: Stars | None = None

    @property
    def n_vertices(self) -> int:
        return int(self.X0.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.F.shape[0])

    @property
    def n_normals(self) -> int:
        return 0 if self.white is None else int(self.white.center.shape[0])

    @property
    def invariant(self) -> bool:
        """Scale-invariant E_orth and E_plan residuals: with planar white faces the raw Eq. 1
        and Eq. 3 residuals are minimised by shrinking quads; the cosine and the sine of the
        edge-plane angle remove that collapse."""
        return self.n_normals > 0

    @property
    def moving(self) -> np.ndarray:
        """``(k,) int64``: the vertices of quads that are not fixed."""
        return np.flatnonzero(self.used & ~self.fixed)

    @property
    def stars(self) -> Stars:
        """The stars of the interior valence-4 vertices (computed once)."""
        if self._stars is None:
            self._stars = regular_stars(self.F, self.n_vertices)
        return self._stars

    @property
    def layout(self) -> Layout:
        nv = self.white.center if self.n_normals else np.zeros(0, dtype=np.int64)
        return Layout(self.n_vertices, nv)


def hinge_values(n_rows: int, width: int, act: np.ndarray, vals: np.ndarray) -> np.ndarray:
    """A hinge's Jacobian values over all its rows, zero outside ``act``:
    ``(k,) rows, (k, width) values -> (n_rows * width,)`` (row-major, as ``rows``/``cols``)."""
    full = np.zeros((n_rows, width))
    full[act] = vals
    return full.ravel()


def vertex_cols(idx: np.ndarray, offset: int = 0) -> np.ndarray:
    """Columns of the three coordinates of each index: ``(k,) -> (k, 3)``."""
    idx = np.asarray(idx, dtype=np.int64)
    return (offset + 3 * idx)[..., None] + np.arange(3, dtype=np.int64)


class Term(abc.ABC):
    """A block of residuals with an analytic sparse Jacobian.

    Subclasses set ``name``, ``hard``, ``n_rows``, ``rows`` and ``cols`` (``(nnz,) int64``,
    the fixed sparsity) in ``__init__`` and implement :meth:`evaluate`.

    ``hard`` terms define convergence and keep their weight; soft terms (closeness, fairness)
    are regularisers whose weight the solver decays so that they never stop the hard terms
    from converging.
    """

    name: str = "term"
    hard: bool = True
    identity: bool = False
    """True when the Jacobian is the identity on ``cols`` (one row per column, value 1): the
    solver then folds the term into the diagonal instead of the Jacobian."""
    n_rows: int = 0
    rows: np.ndarray
    cols: np.ndarray
    hinge: bool = False
    """True for a hinge whose rows are mostly zero: it then has ``width`` (entries per row,
    ``rows``/``cols`` row-major with that many each) and ``evaluate_active(V, N) -> (r (n_rows,),
    act (k,) int64, vals (k, width))``, so that only the non-zero rows are assembled."""
    width: int = 0
    takes_shared: bool = False
    """True when ``evaluate`` (and ``evaluate_active``) take ``shared=``, a dict that lives for
    one evaluation of the problem, to compute what several terms need once (quad diagonals)."""

    # ------------------------------------------------ declarations for the TERMS registry
    key: ClassVar[str | None] = None
    """Registry key (usually ``name``); None for terms that only a registered one builds."""
    weight_option: ClassVar[str | None] = ""
    """Keyword of ``optimize`` that weights the term: ``""`` means ``key``; None means a fixed
    weight ``default_weight`` that is no argument (the term is switched by an option)."""
    default_weight: ClassVar[float | None] = 0.0
    """Default of the weight keyword (``None``: resolved in :meth:`resolve_weight`)."""
    figure: ClassVar[str | None] = None
    """Name of the term's figure of merit in the iteration figures and the result."""
    figure_units: ClassVar[str] = "scaled"
    """The report measures the figure on the result in the solver's units (``"scaled"``) or
    in the input's (``"input"``)."""
    tolerance: ClassVar[str | None] = None
    """Keyword of the convergence tolerance: converged needs ``figure <= tolerance``."""
    tolerance_default: ClassVar[float] = 0.0
    options: ClassVar[dict[str, Any]] = {}
    """Further keywords of ``optimize`` the term reads, with their defaults."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Refuse, when the class is defined, a registry term that cannot be built or measured:
        a ``key`` without its own :meth:`build`, a ``figure`` without its own
        :meth:`figure_value` (a ``TypeError``, like an abstract method left out)."""
        super().__init_subclass__(**kwargs)
        if cls.key and cls.build.__func__ is Term.build.__func__:
            raise TypeError(f"term {cls.__name__} has the registry key {cls.key!r} but no "
                            "build(ctx, weight) classmethod")
        if cls.figure and cls.figure_value.__func__ is Term.figure_value.__func__:
            raise TypeError(f"term {cls.__name__} declares the figure {cls.figure!r} but no "
                            "figure_value(ctx, V) classmethod")

    @classmethod
    def resolve_weight(cls, weight: float | None, given: dict[str, Any]) -> float | None:
        """The weight when the default is context dependent (``given``: the raw keywords)."""
        return weight

    @classmethod
    def check_options(cls, options: dict[str, Any], n_faces: int) -> None:
        """Validate (and normalise in place) the term's options; raise ``SolverError``."""

    @classmethod
    def prepare(cls, ctx: TermContext, weight: float) -> None:
        """Compute what the term and others need before any term is built (see
        :class:`TermContext`)."""

    @classmethod
    def enabled(cls, ctx: TermContext, weight: float) -> bool:
        """Whether :meth:`build` is called (default: a positive weight)."""
        return weight > 0

    @classmethod
    def build(cls, ctx: TermContext, weight: float) -> list["Term"]:
        """The term instances (each gets ``weight``), in the order of the problem's rows.

        Every class with a registry ``key`` overrides it (checked when the class is defined,
        :meth:`__init_subclass__`); an unkeyed helper term builds nothing itself."""
        return []

    @classmethod
    def figure_active(cls, ctx: TermContext, weight: float) -> bool:
        """Whether the figure is measured and tested (default: when the term is enabled)."""
        return cls.enabled(ctx, weight)

    @classmethod
    def figure_value(cls, ctx: TermContext, V: np.ndarray) -> float:
        """The figure at vertex positions ``V (n, 3)`` (scaled or input units).

        Every class that declares a ``figure`` overrides it (checked when the class is
        defined); without a figure there is nothing to measure (nan)."""
        return float("nan")

    @classmethod
    def report_figures(cls, ctx: TermContext, V_out: np.ndarray, Xs: np.ndarray
                       ) -> dict[str, float]:
        """The figures of the result (``V_out`` in input units, ``Xs`` scaled)."""
        assert cls.figure is not None
        return {cls.figure: cls.figure_value(ctx, V_out if cls.figure_units == "input" else Xs)}

    @classmethod
    def shortfall(cls, report: dict[str, float], tol: float, figures: dict[str, float]
                  ) -> str | None:
        """The clause a failed run's message gives for this term (None: nothing to say)."""
        return None

    @abc.abstractmethod
    def evaluate(self, V: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals ``(n_rows,)`` and Jacobian values ``(nnz,)`` aligned with rows/cols.

        Every term defines it; the base class has no residual of its own.
        """

    def residual(self, V: np.ndarray, N: np.ndarray) -> np.ndarray:
        """Residuals only (default: through :meth:`evaluate`)."""
        return self.evaluate(V, N)[0]

    def refresh(self, V: np.ndarray, N: np.ndarray) -> None:
        """Update per-iteration data (foot points...) at an accepted iterate."""
