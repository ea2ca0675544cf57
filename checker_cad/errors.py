"""Exception hierarchy of checker_cad.

Every error carries its evidence as attributes (offending face or vertex indices,
the value that was wrong) and a message that says how to fix the input.
"""

from __future__ import annotations

from typing import Any, Sequence

__all__ = [
    "CheckerCadError",
    "InvertedPanelError",
    "ProjectionError",
    "ParameterError",
    "MeshValidationError",
    "NonQuadFaceError",
    "IndexOutOfRangeError",
    "RepeatedVertexError",
    "NonManifoldError",
    "OrientationError",
    "NonFiniteError",
    "EmptyMeshError",
    "DegenerateFaceError",
    "NotBipartiteError",
    "NotBipartiteWarning",
    "MeshFormatError",
    "SolverError",
    "TargetError",
    "TilingError",
    "BoundaryError",
    "TilingInfeasibleError",
    "SymmetryError",
    "CadInputError",
    "MeshingError",
    "ExportError",
    "OutputLockedError",
    "BackendNotInstalledError",
    "NoFacesError",
    "OpenSurfaceError",
    "FaceTooSmallError",
    "MeshKindError",
    "TilingTimeoutError",
    "TooDenseError",
    "OutputPathError",
    "WriteError",
    "InterruptedRunError",
    "InternalError",
    "EXIT_BAD_INPUT",
    "NothingPanellableError",
    "TimeLimitReachedError",
    "exit_code",
]

#: exit code of every :class:`CheckerCadError` unless the class says otherwise
EXIT_BAD_INPUT = 2


class CheckerCadError(Exception):
    """Base class of every checker_cad error.

    Attributes
    ----------
    exit_code : int
        What ``checker-cad`` exits with on this error (2: bad input or an output that cannot
        be written; 130 / 143: interrupted by SIGINT / SIGTERM).
    """

    exit_code: int = EXIT_BAD_INPUT


# --------------------------------------------------------------------------- mesh
class MeshValidationError(CheckerCadError, ValueError):
    """A quad mesh is not valid input.

    Attributes
    ----------
    faces : tuple of int
        Offending face indices (0-based), possibly empty.
    vertices : tuple of int
        Offending vertex indices (0-based), possibly empty.
    """

    def __init__(
        self,
        message: str,
        *,
        faces: Sequence[int] = (),
        vertices: Sequence[int] = (),
        **evidence: Any,
    ) -> None:
        super().__init__(message)
        self.faces = tuple(int(f) for f in faces)
        self.vertices = tuple(int(v) for v in vertices)
        self.evidence = evidence


class NonQuadFaceError(MeshValidationError):
    """A face does not have exactly four vertices."""


class IndexOutOfRangeError(MeshValidationError):
    """A face refers to a vertex index that does not exist."""


class RepeatedVertexError(MeshValidationError):
    """A face uses the same vertex twice."""


class NonManifoldError(MeshValidationError):
    """An edge is shared by more than two faces, or a vertex has more than one fan."""


class OrientationError(MeshValidationError):
    """Two faces that share an edge traverse it in the same direction."""


class NonFiniteError(MeshValidationError):
    """A coordinate is NaN or infinite."""


class EmptyMeshError(MeshValidationError):
    """The mesh has no faces (or no vertices)."""


class DegenerateFaceError(MeshValidationError):
    """A face has a zero-length diagonal or zero area."""


class NotBipartiteError(MeshValidationError):
    """The vertex graph has an odd cycle, so the two diagonal meshes do not exist."""


class NotBipartiteWarning(UserWarning):
    """Warns that a non-bipartite mesh falls back to the lambda = 1/2 pattern."""


class MeshFormatError(CheckerCadError, ValueError):
    """A mesh or pattern file could not be parsed.

    Attributes
    ----------
    path : str or None
    line : int or None
        1-based line number of the offending line, where known.
    """

    def __init__(self, message: str, *, path: str | None = None, line: int | None = None) -> None:
        super().__init__(message)
        self.path = path
        self.line = line


# ------------------------------------------------------------------------- solver
class SolverError(CheckerCadError, RuntimeError):
    """The optimizer could not be set up or run."""


class TargetError(SolverError, ValueError):
    """An optimisation target cannot be reached (e.g. a diagonal ratio <= 0)."""


# ------------------------------------------------------------------------- tiling
class TilingError(CheckerCadError):
    """Base class of the 2D tiler's errors."""


class BoundaryError(TilingError, ValueError):
    """A boundary or hole loop is not admissible.

    Attributes
    ----------
    index : int or None
        Index of the offending half-edge in the loop, where known.
    """

    def __init__(self, message: str, *, index: int | None = None, **evidence: Any) -> None:
        super().__init__(message)
        self.index = index
        self.evidence = evidence


class TilingInfeasibleError(TilingError):
    """The domain cannot be tiled with the chosen tile set."""


class SymmetryError(TilingError, ValueError):
    """An unknown symmetry, or one the boundary does not have."""


# ---------------------------------------------------------------------------- CAD
class CadInputError(CheckerCadError, ValueError):
    """A CAD shape or file cannot be used as input (no faces, open edges, too small...)."""


class MeshingError(CheckerCadError, RuntimeError):
    """Quad meshing failed.

    Attributes
    ----------
    tried : tuple of str
        The meshing algorithms that were tried, in order.
    """

    def __init__(self, message: str, *, tried: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.tried = tuple(tried)


class OpenLoopError(MeshingError):
    """A boundary layer's kept cells have a boundary that does not close into vertex loops (a
    cell touching the rest at one vertex only, a split patch).

    Attributes
    ----------
    vertices : tuple of int
        The open chain, from its start to the vertex without a successor.
    """

    def __init__(self, message: str, *, vertices: Sequence[int] = ()) -> None:
        super().__init__(message, tried=("whole-cell",))
        self.vertices = tuple(int(v) for v in vertices)


class ExportError(CheckerCadError, RuntimeError):
    """Writing an output file failed.

    Attributes
    ----------
    path : str or None
        The file (or folder) that could not be written.
    errno : int or None
        The operating system's error number (``errno.ENOSPC``: the disk is full), where known.
    """

    def __init__(self, message: str, *, path: str | None = None, errno: int | None = None) -> None:
        super().__init__(message)
        self.path = None if path is None else str(path)
        self.errno = errno


class InvertedPanelError(ExportError):
    """A panel's solid has non-positive volume (its pattern face folds over, its normals point
    the wrong way, or the panel is too thick for it).

    Attributes
    ----------
    panel_id : int
    volume : float
    """

    def __init__(self, message: str, *, panel_id: int, volume: float) -> None:
        super().__init__(message)
        self.panel_id = int(panel_id)
        self.volume = float(volume)


class OutputPathError(ExportError):
    """The output folder cannot hold the outputs: it is a file, sits under a file, cannot be
    created or written, or a folder has the name of an output file. Raised before any work."""


class WriteError(ExportError):
    """The operating system refused a write while the outputs were being saved (disk full,
    quota, I/O error); nothing partial is left behind."""


class OutputLockedError(ExportError):
    """Another live run writes into the same output folder.

    Attributes
    ----------
    pid : int
        The process holding the lock.
    """

    def __init__(self, message: str, *, pid: int = 0) -> None:
        super().__init__(message)
        self.pid = int(pid)


class BackendNotInstalledError(CheckerCadError, ImportError):
    """An optional backend (a CAD kernel, a mesher, ...) is missing."""


class NoFacesError(CadInputError):
    """A CAD shape has no faces (a wire, an edge, a vertex or an empty compound)."""


class OpenSurfaceError(CadInputError):
    """A surface expected to be closed has open (free) edges.

    Attributes
    ----------
    n_open_edges : int
        Number of free edges found.
    """

    def __init__(self, message: str, *, n_open_edges: int = 0) -> None:
        super().__init__(message)
        self.n_open_edges = int(n_open_edges)


class FaceTooSmallError(CadInputError):
    """A face (or a whole shape) is too small for the requested edge length.

    Attributes
    ----------
    size : float
        The extent that was too small, in model units.
    edge_length : float
        The requested edge length.
    """

    def __init__(self, message: str, *, size: float = 0.0, edge_length: float = 0.0) -> None:
        super().__init__(message)
        self.size = float(size)
        self.edge_length = float(edge_length)


class NothingPanellableError(CadInputError):
    """No smooth region of a shape could be panelled (each was too narrow or failed).

    Attributes
    ----------
    skipped : list of dict
        Per region: ``region``, ``faces``, ``area``, ``reason``.
    """

    def __init__(self, message: str, *, skipped: list | None = None) -> None:
        super().__init__(message)
        self.skipped = list(skipped or [])


class TimeLimitReachedError(CheckerCadError):
    """The run's time limit (``--time-limit``) ran out; exit code 1 (a target missed).

    Attributes
    ----------
    stage : str
        The stage the run had reached (``"remesh"``, ``"optimise"``, ...).
    """

    exit_code = 1

    def __init__(self, message: str, *, stage: str = "") -> None:
        super().__init__(message)
        self.stage = str(stage)


class TooDenseError(CadInputError):
    """The requested density would give far more control quads than the limit.

    Attributes
    ----------
    estimate : int
        Estimated number of quads (surface area / edge length squared).
    limit : int
        The limit (``max_faces``).
    min_edge_length : float
        The smallest edge length that stays within the limit, in model units.
    memory, available : int or None
        When the memory is the limit: the estimated peak bytes and the bytes available.
    """

    def __init__(self, message: str, *, estimate: int = 0, limit: int = 0,
                 min_edge_length: float = 0.0, memory: int | None = None,
                 available: int | None = None) -> None:
        super().__init__(message)
        self.estimate = int(estimate)
        self.limit = int(limit)
        self.min_edge_length = float(min_edge_length)
        self.memory = memory
        self.available = available


class MeshKindError(CadInputError):
    """A mesh file holds faces that are neither all triangles nor all quads.

    Attributes
    ----------
    face : int or None
        Index (0-based) of the first offending face.
    n_sides : int or None
        Its number of sides.
    """

    def __init__(self, message: str, *, face: int | None = None, n_sides: int | None = None) -> None:
        super().__init__(message)
        self.face = face
        self.n_sides = n_sides


class TilingTimeoutError(TilingError):
    """The time limit ran out before any complete tiling was found (raise --time-limit)."""


class TilingSizeError(TilingError, ValueError):
    """The domain's model would not fit in the available memory (refused before enumeration).

    Attributes
    ----------
    estimate : SizeEstimate or None
        Predicted points, placements, tiles and bytes.
    available : int or None
        Bytes available.
    scale : float or None
        Largest linear scale of the domain that fits.
    """

    def __init__(self, message: str, *, estimate: object = None, available: int | None = None,
                 scale: float | None = None) -> None:
        super().__init__(message)
        self.estimate = estimate
        self.available = available
        self.scale = scale


class ParameterError(CheckerCadError, ValueError):
    """A parameter is outside its valid range (the message gives the range).

    Attributes
    ----------
    evidence : dict
        The offending value and the bound or estimate it was checked against.
    """

    def __init__(self, message: str, **evidence: Any) -> None:
        super().__init__(message)
        self.evidence = evidence


class ProjectionError(TilingError):
    """The integer projection P^2 cannot represent this domain's tiling; the 4D space can
    (``space="4d"``, CLI ``--space 4d``). ``space="auto"`` switches to 4D by itself."""


class InterruptedRunError(CheckerCadError):
    """The run was interrupted by SIGINT (Ctrl-C) or SIGTERM; no partial file was left.

    Attributes
    ----------
    signum : int
        The signal number; the exit code is ``128 + signum`` (130, 143).
    """

    def __init__(self, message: str, *, signum: int = 2) -> None:
        super().__init__(message)
        self.signum = int(signum)
        self.exit_code = 128 + self.signum


class InternalError(CheckerCadError, RuntimeError):
    """A failure that no specific check anticipated (a bug: please report it with the input).

    Attributes
    ----------
    original : BaseException
        The exception that was raised (``--debug`` prints its traceback).
    """

    def __init__(self, message: str, *, original: BaseException) -> None:
        super().__init__(message)
        self.original = original


def exit_code(err: BaseException) -> int:
    """The documented exit code of an error (2 for a :class:`CheckerCadError` by default)."""
    return int(getattr(err, "exit_code", EXIT_BAD_INPUT))
