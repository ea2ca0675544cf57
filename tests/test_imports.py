"""``import checker_cad`` must stay free of CAD kernels and solvers (checked in a fresh process)."""

import json
import subprocess
import sys

HEAVY = ["build123d", "cadquery", "OCP", "gmsh", "ortools", "manifold3d", "trimesh"]


def _modules_after(stmt: str) -> set[str]:
    code = f"import sys, json\n{stmt}\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_import_checker_cad_is_light():
    mods = _modules_after("import checker_cad")
    roots = {m.split(".")[0] for m in mods}
    assert not roots & set(HEAVY), roots & set(HEAVY)


def test_core_subpackages_are_light():
    mods = _modules_after("import checker_cad.mesh, checker_cad.io, checker_cad.tiling.lattice")
    roots = {m.split(".")[0] for m in mods}
    assert not roots & set(HEAVY)
    assert "checker_cad.mesh.quadmesh" in mods


#: what ``checker-cad --help`` must not load (the issue's list: each costs 0.1-2 s to import)
HELP_FORBIDDEN = {"build123d", "cadquery", "OCP", "gmsh", "ortools", "manifold3d", "trimesh",
                  "scipy", "matplotlib"}


def _help_modules(argv: list[str]) -> set[str]:
    stmt = ("from checker_cad.cli import main\n"
            "try:\n"
            f"    main({argv!r})\n"
            "except SystemExit:\n"
            "    pass")
    return {m.split(".")[0] for m in _modules_after(stmt)}


def test_cli_help_is_light():
    roots = _help_modules(["--help"])
    assert not roots & HELP_FORBIDDEN, roots & HELP_FORBIDDEN
    assert "checker_cad" in roots


def test_every_subcommand_help_is_light():
    from checker_cad.cli import COMMANDS

    for name in COMMANDS:
        roots = _help_modules([name, "--help"])
        assert not roots & HELP_FORBIDDEN, (name, roots & HELP_FORBIDDEN)


# --------------------------------------------------------------------------- import graph
# Static imports of every checker_cad module (``ast``, lazy ones inside functions included,
# and the targets of the packages' lazy-export tables), checked for upward imports between
# layers and for cycles between modules.
import ast
import re
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "checker_cad"

#: layer rank of each sub-package; a module may import only its own rank or below.
#: Root modules (checker_cad.errors, .typing, .projection, ...) are at the bottom; the root
#: package ``checker_cad`` itself is the facade (it loads the pipeline on demand).
LAYERS: dict[str, int] = {
    "mesh": 0, "solve": 0, "tiling": 0, "io": 0,
    "adapters": 1, "fabrication": 1, "render": 1,
    "pipeline": 2,
    "cad": 3,
    "cli": 4,
}
ROOT_RANK = 3


def module_files(package_dir: Path) -> dict[str, tuple[Path, bool]]:
    """Module name -> (file, is a package ``__init__``) for each ``.py`` file in ``package_dir``."""
    out: dict[str, tuple[Path, bool]] = {}
    for p in sorted(package_dir.rglob("*.py")):
        parts = list(p.relative_to(package_dir.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        out[".".join(parts)] = (p, is_pkg)
    return out


def _absolute(node: ast.ImportFrom, module: str, is_pkg: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _lazy_targets(tree: ast.Module, root: str) -> list[str]:
    """Modules named by string constants that are nothing but a module path, optionally with
    ``:attribute`` (lazy-export tables ``{"name": "pkg.mod"}``, registries' ``"pkg.mod:func"``);
    logger names (``logging.getLogger("pkg.mod")``) are names, not imports."""
    pattern = re.compile(rf"{root}(\.\w+)+(:\w+)?")
    loggers = {id(arg) for node in ast.walk(tree) if isinstance(node, ast.Call)
               and getattr(node.func, "attr", getattr(node.func, "id", None)) == "getLogger"
               for arg in node.args}
    return [node.value.partition(":")[0] for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and id(node) not in loggers and pattern.fullmatch(node.value)]


def import_graph(package_dir: Path) -> dict[str, set[str]]:
    """Module -> the package modules it imports (statically, anywhere in the file).

    ``from a.b import c`` counts as importing ``a.b.c`` when that is a module, else ``a.b``;
    importing ``a.b.c`` also runs the ``__init__`` of ``a.b`` (not counted for the importer's
    own enclosing packages, which are already loading).
    """
    root = package_dir.name
    mods = module_files(package_dir)
    graph: dict[str, set[str]] = {}
    for mod, (path, is_pkg) in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        raw: list[str] = _lazy_targets(tree, root)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                raw += [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _absolute(node, mod, is_pkg)
                for a in node.names:
                    raw.append(f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base)
        deps: set[str] = set()
        for name in raw:
            if name.split(".")[0] != root:
                continue
            while name not in mods and "." in name:
                name = name.rsplit(".", 1)[0]
            deps.add(name)
            anc = name
            while "." in anc:  # the enclosing packages' __init__ run first
                anc = anc.rsplit(".", 1)[0]
                deps.add(anc)
        graph[mod] = {d for d in deps if d != mod and not mod.startswith(d + ".")}
    return graph


def rank(module: str, layers: dict[str, int] = LAYERS, root_rank: int = ROOT_RANK) -> int:
    parts = module.split(".")
    if len(parts) == 1:
        return root_rank
    return layers.get(parts[1], 0)


def upward_imports(graph: dict[str, set[str]], **kw) -> list[tuple[str, str]]:
    return sorted((m, d) for m, ds in graph.items() for d in ds if rank(d, **kw) > rank(m, **kw))


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on_stack.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return sorted(out)


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The graph between sub-packages (``checker_cad.io`` -> ``checker_cad.tiling`` ...)."""
    def pkg(m: str) -> str:
        return ".".join(m.split(".")[:2])

    out: dict[str, set[str]] = {}
    for m, ds in graph.items():
        out.setdefault(pkg(m), set()).update(pkg(d) for d in ds if pkg(d) != pkg(m))
    return out


@pytest.fixture(scope="module")
def graph():
    return import_graph(PACKAGE_DIR)


def test_graph_sees_the_package(graph):
    # the walk reads every module, lazy imports included
    assert "checker_cad.cad.build123d_objects" in graph
    assert "checker_cad.pipeline" in graph["checker_cad.cad.build123d_objects"]  # lazy, in a method
    assert "checker_cad.mesh.cleanup" in graph["checker_cad.adapters.inputs"]  # lazy, in a function
    assert "checker_cad.adapters.projector" in graph["checker_cad.adapters"]  # lazy-export table
    assert "checker_cad.fabrication.kit_exporters" in graph["checker_cad.fabrication.exporters"]  # registry


def test_no_upward_imports(graph):
    assert upward_imports(graph) == []


def test_no_import_cycles(graph):
    assert cycles(graph) == []


def test_no_cycles_between_subpackages(graph):
    # a layer's sub-packages may use each other one way only (io does not import tiling)
    assert cycles(package_graph(graph)) == []


def test_adapters_import_neither_pipeline_nor_cad(graph):
    bad = [(m, d) for m, ds in graph.items() if m.startswith("checker_cad.adapters")
           for d in ds if d.startswith(("checker_cad.pipeline", "checker_cad.cad"))]
    assert bad == []


def test_checks_catch_planted_violations():
    g = {
        "checker_cad.mesh.a": {"checker_cad.pipeline.x"},  # upward
        "checker_cad.pipeline.x": {"checker_cad.pipeline.y"},
        "checker_cad.pipeline.y": {"checker_cad.pipeline.x", "checker_cad.errors"},  # cycle
        "checker_cad.errors": set(),
        "checker_cad.cli.z": {"checker_cad.cad.w", "checker_cad"},  # downward: fine
        "checker_cad.cad.w": set(),
        "checker_cad": set(),
    }
    assert upward_imports(g) == [("checker_cad.mesh.a", "checker_cad.pipeline.x")]
    assert cycles(g) == [["checker_cad.pipeline.x", "checker_cad.pipeline.y"]]
    g["checker_cad.mesh.a"] = set()
    g["checker_cad.pipeline.y"] = {"checker_cad.errors"}
    assert upward_imports(g) == [] and cycles(g) == []


def test_walk_catches_planted_violations_in_source(tmp_path):
    pkg = tmp_path / "checker_cad"
    for sub in ("mesh", "pipeline", "adapters"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
    (pkg / "__init__.py").write_text("")
    # a lazy upward import, a relative import, a cycle b <-> c and an upward lazy-export table
    (pkg / "mesh" / "a.py").write_text("def f():\n    from checker_cad.pipeline import b\n")
    (pkg / "pipeline" / "b.py").write_text("from . import c\n")
    (pkg / "pipeline" / "c.py").write_text("import checker_cad.pipeline.b\n")
    (pkg / "adapters" / "__init__.py").write_text(
        '_LAZY = {"x": "checker_cad.pipeline.b:x"}\nlog = logging.getLogger("checker_cad.cli")\n')
    g = import_graph(pkg)
    assert g["checker_cad.mesh.a"] == {"checker_cad.pipeline", "checker_cad.pipeline.b"}
    assert g["checker_cad.pipeline.b"] == {"checker_cad.pipeline.c"}
    # the table counts, the logger name does not
    assert g["checker_cad.adapters"] == {"checker_cad.pipeline", "checker_cad.pipeline.b"}
    assert {m for m, _ in upward_imports(g)} == {"checker_cad.adapters", "checker_cad.mesh.a"}
    assert cycles(g) == [["checker_cad.pipeline.b", "checker_cad.pipeline.c"]]
