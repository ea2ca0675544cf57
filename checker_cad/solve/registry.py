"""The registry of the optimizer's energy terms: :data:`TERMS`.

Every entry is a :class:`~checker_cad.solve.residuals.base.Term` subclass that declares its
``key``, the keyword and default of its weight, its figure of merit, the keyword and default
of its tolerance, and its further options (see the class attributes of ``Term``). The table
drives :func:`checker_cad.solve.optimize`: the keywords it accepts, the weights of the
problem, the stopping test (every active figure at most its tolerance) and the report. A new
term is one class and one line::

    TERMS["toy"] = ToyTerm          # or register_term(ToyTerm)

The order of the table is the order of the problem's rows.
"""

from __future__ import annotations

from typing import Any

from checker_cad.errors import SolverError
from checker_cad.solve.residuals.base import Term
from checker_cad.solve.residuals.close import AnchorTerm, SlideTerm
from checker_cad.solve.residuals.curve import CurveSlideTerm
from checker_cad.solve.residuals.orth import DiagonalGuardTerm, OrientTerm, OrthTerm
from checker_cad.solve.residuals.planar import PlanarTerm
from checker_cad.solve.residuals.shape import AspectGuardTerm, CongruenceTerm, FairTerm, RatioTerm

__all__ = ["TERMS", "UnknownTermError", "register_term", "term_keywords", "weight_keyword"]


class UnknownTermError(SolverError, KeyError):
    """A weight or a keyword names no registered term (or no term of the problem).

    Attributes
    ----------
    name : str
        The unknown name.
    known : tuple of str
        The names that would have been accepted.
    """

    def __init__(self, message: str, name: str = "", known: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.name = name
        self.known = tuple(known)

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


#: the registered terms by key, in the order of the problem's rows
TERMS: dict[str, type[Term]] = {
    cls.key: cls  # type: ignore[misc]
    for cls in (OrthTerm, OrientTerm, DiagonalGuardTerm, AspectGuardTerm, RatioTerm,
                CongruenceTerm,
                PlanarTerm, SlideTerm, CurveSlideTerm, AnchorTerm, FairTerm)
}


def register_term(cls: type[Term]) -> type[Term]:
    """Add a term class to :data:`TERMS` under its ``key`` (usable as a class decorator).

    Raises
    ------
    SolverError
        The class has no ``key``, or one of its keywords clashes with another term's
        keyword of a different default.
    """
    if not cls.key:
        raise SolverError(f"{cls.__name__} has no registry key (class attribute 'key')")
    term_keywords({**TERMS, cls.key: cls})  # raises on a clash
    TERMS[cls.key] = cls
    return cls


def weight_keyword(cls: type[Term]) -> str | None:
    """The keyword of ``optimize`` that weights ``cls`` (None: a fixed weight)."""
    if cls.weight_option is None:
        return None
    return cls.weight_option or cls.key


def term_keywords(terms: dict[str, type[Term]] | None = None) -> dict[str, Any]:
    """Every keyword the registered terms add to ``optimize``, with its default: the
    weights, the tolerances and the options.

    Raises
    ------
    SolverError
        Two terms declare one keyword with different defaults.
    """
    out: dict[str, Any] = {}
    owner: dict[str, str] = {}
    for key, cls in (TERMS if terms is None else terms).items():
        items: list[tuple[str, Any]] = list(cls.options.items())
        w = weight_keyword(cls)
        if w is not None:
            items.append((w, cls.default_weight))
        if cls.tolerance is not None:
            items.append((cls.tolerance, cls.tolerance_default))
        for name, default in items:
            if name in out and not _same(out[name], default):
                raise SolverError(f"terms {owner[name]!r} and {key!r} both declare the keyword "
                                  f"{name!r}, with the defaults {out[name]!r} and {default!r}")
            out.setdefault(name, default)
            owner.setdefault(name, key)
    return out


def _same(a: Any, b: Any) -> bool:
    return a is b or (type(a) is type(b) and a == b)
