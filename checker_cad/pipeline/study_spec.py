"""A study spec (TOML) read, checked against the commands' own parsers, and sampled into variants.

A spec names one base design and the options that vary::

    [base]                  # exactly one of: tile (a --shape), outline, boundary, surface, mesh
    tile = "12gon:3"
    [grid]                  # every combination of these lists
    lam = [0.3, 0.5, 0.7]
    symmetry = ["none", "rot4"]
    [sample]                # optional: n random or latin-hypercube draws, with a seed
    n = 8
    method = "latin-hypercube"
    seed = 1
    time_limit = [2, 10]    # a range [low, high] (integers: integer draws)
    style = {choices = ["smooth", "fractured"]}
    [options]               # fixed for every variant
    workers = 1
    [report]                # optional: the contact sheet's order and the Pareto plot's axes
    sort_by = "classes"
    pareto = ["classes", "max_distance_rel"]

Every key of ``[grid]``, ``[sample]`` and ``[options]`` is a long option of the command the
base runs (``tile`` for tile/outline/boundary, ``demo`` for ``surface = "demo"``,
``panelize`` for any other surface or CAD/mesh file, ``optimize`` for a quad ``mesh``), with
dashes as underscores; its values go through that option's own argparse type function, and
each variant's command line is parsed by the command's own parser and turned into the
pipeline function's keywords by the command's own ``options_from_args``. The value
``"none"`` leaves the option out. The parsers are the CLI's, so they are passed in
(:class:`CommandForm`; ``checker_cad.cli.study.command_forms()`` builds them): the pipeline
does not import the CLI.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from checker_cad.errors import CheckerCadError

__all__ = [
    "BASE_KINDS",
    "FIGURES",
    "CommandForm",
    "StudyError",
    "StudySpec",
    "Variant",
    "file_sha256",
    "load_spec",
]

#: the [base] keys, and the command each runs (``surface`` runs demo or panelize)
BASE_KINDS: dict[str, str] = {"tile": "tile", "outline": "tile", "boundary": "tile",
                              "surface": "panelize", "mesh": "optimize"}

#: the tile command's option that takes each tiler base
_TILE_SOURCE = {"tile": "--shape", "outline": "--outline", "boundary": "--boundary"}

#: the figures of a row (:mod:`checker_cad.pipeline.study_variant`), for sort_by / pareto
FIGURES = ("max_angle_dev_deg", "max_planarity", "max_distance", "max_distance_rel",
           "aspect_min", "aspect_max", "n_panels", "n_black", "n_white", "rect_classes",
           "classes", "sheets",
           "total_area", "mass", "tiles", "wall_s")

_TABLES = ("base", "grid", "sample", "options", "kit", "report")
#: the commands whose variants can be thickened into a kit by ``[kit]`` (the others write theirs)
KIT_COMMANDS = ("tile", "optimize")
_SAMPLE_KEYS = ("n", "method", "seed")
_SAMPLERS = ("random", "latin-hypercube")
#: parser destinations a spec never sets (the study owns the output and the progress)
_NOT_OPTIONS = {"out", "help", "no_progress", "input", "mesh"}


class StudyError(CheckerCadError, ValueError):
    """A study spec or a study folder that cannot be used (exit code 2).

    Attributes
    ----------
    key : str or None
        The offending spec key, when there is one.
    valid : tuple of str
        The valid keys, for an unknown one.
    """

    def __init__(self, message: str, *, key: str | None = None, valid: tuple[str, ...] = ()):
        super().__init__(message)
        self.key = key
        self.valid = tuple(valid)


@dataclass(frozen=True)
class CommandForm:
    """A command's argparse parser and its ``options_from_args`` (from ``checker_cad.cli``)."""

    parser: argparse.ArgumentParser
    options_from_args: Callable[[argparse.Namespace], dict[str, Any]]


@dataclass
class Variant:
    """One point of the study.

    Attributes
    ----------
    key : str
        12 hex digits of the sha256 of the command, its command line and the input's sha256.
    params : dict
        The varied options, as the spec gives them (``"none"`` included).
    argv : list of str
        The command line (without ``--out``), as ``checker-cad`` would be called.
    kwargs : dict
        The pipeline function's keywords (``options_from_args`` of the parsed ``argv``).
    kit : dict or None
        The keywords of :func:`~checker_cad.pipeline.kit.kit_from_pattern` for this variant's
        kit (tile and optimize bases: ``[kit]`` and the varied kit options), None for none.
    """

    key: str
    params: dict[str, Any]
    argv: list[str]
    kwargs: dict[str, Any]
    kit: dict[str, Any] | None = None


@dataclass
class StudySpec:
    """A checked spec: its base, its command and its variants (:func:`load_spec`)."""

    source: str
    base_kind: str
    base: str
    command: str
    input_path: str | None
    input_sha256: str
    varied: list[str]
    fixed: dict[str, Any]
    variants: list[Variant]
    kit: dict[str, Any] | None = None
    sort_by: str = "rect_classes"
    pareto: tuple[str, str] = ("rect_classes", "max_distance_rel")
    raw: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def study_id(self) -> str:
        """The sha256 of the command, the input and the variants' keys (one study, one id)."""
        data = {"command": self.command, "base": [self.base_kind, self.base],
                "input": self.input_sha256, "variants": sorted(v.key for v in self.variants)}
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def load_spec(source: str | Path | Mapping[str, Any], commands: Mapping[str, CommandForm],
              *, base_dir: str | Path | None = None) -> StudySpec:
    """Read and check a spec (a TOML file or its parsed mapping) and list its variants.

    Parameters
    ----------
    source : path-like or mapping
    commands : mapping of str to CommandForm
        ``"tile"``, ``"panelize"``, ``"optimize"``, ``"demo"`` (the CLI's parsers).
    base_dir : path-like, optional
        Folder of relative input paths (default: the spec file's, else the working folder).

    Raises
    ------
    StudyError
        Unreadable TOML, an unknown table or key (named, with the valid ones), a value of the
        wrong type or range, or a variant its command's parser refuses.
    """
    raw, name, folder = _read(source)
    folder = Path(base_dir) if base_dir is not None else folder
    _only(raw, _TABLES, "the spec", "tables")
    kind, base, command, input_path, sha = _base(raw.get("base"), folder)
    form = commands[command]
    own = _option_table(form.parser, command)
    # tile and optimize bases: `checker-cad kit`'s options may vary too (each variant's kit)
    kit_table = (_option_table(commands["kit"].parser, "kit")
                 if command in KIT_COMMANDS and "kit" in commands else {})
    table = {**kit_table, **own}
    grid = _table(raw, "grid")
    options = _table(raw, "options")
    sample = _table(raw, "sample")
    seen: dict[str, str] = {}
    for tname, t in (("grid", grid), ("options", options),
                     ("sample", {k: v for k, v in sample.items() if k not in _SAMPLE_KEYS})):
        for key in t:
            _check_key(key, tname, table, command)
            if key in kit_table and key not in own and raw.get("kit") is None:
                raise StudyError(f"[{tname}] {key} is an option of `checker-cad kit`: add a [kit] "
                                 "table (with the thickness) for every variant's kit", key=key)
            fixed_kit = raw.get("kit") if isinstance(raw.get("kit"), dict) else {}
            if key not in seen and key in fixed_kit and key in kit_table:
                seen[key] = "kit"
            if key in seen:
                raise StudyError(f"option {key!r} is in both [{seen[key]}] and [{tname}]", key=key)
            seen[key] = tname
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise StudyError(f"[grid] {key} must be a non-empty list of values, got {values!r}",
                             key=key)
        for v in values:
            _argv_for(key, table[key], v, "grid")
    for key, value in options.items():
        _argv_for(key, table[key], value, "options")
    points = _combine(grid, _draws(sample, table))
    base_argv = _base_argv(kind, base, command, input_path)
    kit_argv, kit = _kit(raw.get("kit"), command, commands)
    kit_keys = set(kit_table) - set(own)
    variants = [_variant(form, command, base_argv, table, {**p, **options}, p, sha, i,
                         (kit_argv, kit_keys, commands.get("kit")))
                for i, p in enumerate(points)]
    _unique(variants)
    spec = StudySpec(name, kind, base, command, input_path, sha,
                     varied=list(grid) + [k for k in sample if k not in _SAMPLE_KEYS],
                     fixed=dict(options), variants=variants, kit=kit, raw=raw)
    _report_table(raw.get("report"), spec)
    return spec


# --------------------------------------------------------------------------- reading
def _read(source: Any) -> tuple[dict[str, Any], str, Path]:
    if isinstance(source, Mapping):
        return dict(source), "<mapping>", Path.cwd()
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    path = Path(source)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise StudyError(f"cannot read the study spec {path}: {err.strerror or err}") from err
    try:
        return tomllib.loads(text), str(path), path.resolve().parent
    except tomllib.TOMLDecodeError as err:
        raise StudyError(f"{path} is not valid TOML: {err}") from err


def _only(mapping: Mapping[str, Any], allowed: tuple[str, ...], where: str, what: str) -> None:
    for key in mapping:
        if key not in allowed:
            raise StudyError(f"unknown {what[:-1]} {key!r} in {where}; valid {what}: "
                             + ", ".join(allowed), key=key, valid=allowed)


def _table(raw: Mapping[str, Any], name: str) -> dict[str, Any]:
    t = raw.get(name, {})
    if not isinstance(t, dict):
        raise StudyError(f"[{name}] must be a table of options, got {t!r}")
    return dict(t)


def _base(base: Any, folder: Path) -> tuple[str, str, str, str | None, str]:
    """(kind, value, command, input file or None, input sha256)."""
    if not isinstance(base, dict) or len(base) != 1:
        got = "nothing" if not base else ", ".join(base) if isinstance(base, dict) else repr(base)
        raise StudyError("[base] must name exactly one of " + ", ".join(BASE_KINDS)
                         + f" (got {got})", valid=tuple(BASE_KINDS))
    (kind, value), = base.items()
    _only({kind: 0}, tuple(BASE_KINDS), "[base]", "keys")
    if not isinstance(value, str) or not value:
        raise StudyError(f"[base] {kind} must be a non-empty string, got {value!r}", key=kind)
    command = BASE_KINDS[kind]
    if kind == "surface" and value == "demo":
        return kind, value, "demo", None, hashlib.sha256(b"demo").hexdigest()
    if kind in ("tile", "boundary"):
        return kind, value, command, None, hashlib.sha256(f"{kind}:{value}".encode()).hexdigest()
    path = Path(value) if Path(value).is_absolute() else folder / value
    if not path.is_file():
        raise StudyError(f"[base] {kind} = {value!r}: no such file ({path})", key=kind)
    return kind, value, command, str(path.resolve()), file_sha256(path)


def _base_argv(kind: str, base: str, command: str, input_path: str | None) -> list[str]:
    if command == "tile":
        return [_TILE_SOURCE[kind], input_path or base]
    return [] if command == "demo" else [str(input_path)]


# --------------------------------------------------------------------------- options
def _option_table(parser: argparse.ArgumentParser, command: str) -> dict[str, argparse.Action]:
    """Spec key (a long option, dashes as underscores) -> its argparse action."""
    out: dict[str, argparse.Action] = {}
    for action in parser._actions:
        if action.dest in _NOT_OPTIONS or not action.option_strings:
            continue
        for opt in action.option_strings:
            if not opt.startswith("--") or opt in _TILE_SOURCE.values() and command == "tile":
                continue
            if isinstance(action, argparse.BooleanOptionalAction) and opt.startswith("--no-"):
                continue
            out[opt[2:].replace("-", "_")] = action
    return out


def _check_key(key: str, where: str, table: Mapping[str, Any], command: str) -> None:
    if key not in table:
        valid = tuple(sorted(table))
        raise StudyError(f"unknown option {key!r} in [{where}]: not an option of `checker-cad "
                         f"{command}`; valid keys: " + ", ".join(valid), key=key, valid=valid)


def _argv_for(key: str, action: argparse.Action, value: Any, where: str) -> list[str]:
    """The command-line words of ``key = value``, checked by the option's own type."""
    opt = "--" + key.replace("_", "-")
    if value == "none":
        return []
    if isinstance(action, argparse.BooleanOptionalAction):
        if not isinstance(value, bool):
            raise StudyError(f"[{where}] {key} = {value!r}: expected true or false", key=key)
        return [opt] if value else ["--no-" + opt[2:]]
    if action.nargs == 0:
        if not isinstance(value, bool):
            raise StudyError(f"[{where}] {key} = {value!r}: {opt} is a switch, expected true "
                             "or false", key=key)
        return [opt] if value else []
    if isinstance(action.nargs, int) and action.nargs > 1:  # e.g. sheet = [2500, 1250]
        if not (isinstance(value, list) and len(value) == action.nargs
                and not any(isinstance(x, (bool, list, dict)) for x in value)):
            raise StudyError(f"[{where}] {key} = {value!r}: expected a list of {action.nargs} "
                             "values", key=key)
        for x in value:
            _convert(key, action, _text(x), where)
        return [opt, *(_text(x) for x in value)]
    items = value if isinstance(action, argparse._AppendAction) and isinstance(value, list) else [value]
    words: list[str] = []
    for item in items:
        if isinstance(item, (bool, list, dict)):
            raise StudyError(f"[{where}] {key} = {item!r}: expected a "
                             f"{getattr(action.type, '__name__', 'string')} value", key=key)
        text = _text(item)
        _convert(key, action, text, where)
        words += [opt, text]
    return words


def _text(value: Any) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def _convert(key: str, action: argparse.Action, text: str, where: str) -> Any:
    """``text`` through the option's type function and choices (a StudyError otherwise)."""
    try:
        value = action.type(text) if callable(action.type) else text
    except (argparse.ArgumentTypeError, TypeError, ValueError) as err:
        msg = str(err) or f"invalid {getattr(action.type, '__name__', 'value')}"
        raise StudyError(f"[{where}] {key} = {text}: {msg}", key=key) from None
    if action.choices is not None and value not in action.choices:
        raise StudyError(f"[{where}] {key} = {text!r}: choose from "
                         + ", ".join(map(str, action.choices)), key=key,
                         valid=tuple(map(str, action.choices)))
    return value


# --------------------------------------------------------------------------- sampling
def _draws(sample: Mapping[str, Any], table: Mapping[str, argparse.Action]) -> list[dict[str, Any]]:
    """The ``[sample]`` draws (an empty list without ranges)."""
    ranges = {k: v for k, v in sample.items() if k not in _SAMPLE_KEYS}
    if not sample:
        return []
    n, method, seed = sample.get("n"), sample.get("method", "random"), sample.get("seed", 0)
    if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
        raise StudyError(f"[sample] n must be a positive integer, got {n!r}", key="n")
    if method not in _SAMPLERS:
        raise StudyError(f"[sample] method = {method!r}: choose from " + ", ".join(_SAMPLERS),
                         key="method", valid=_SAMPLERS)
    if not (isinstance(seed, int) and not isinstance(seed, bool)):
        raise StudyError(f"[sample] seed must be an integer, got {seed!r}", key="seed")
    if not ranges:
        raise StudyError("[sample] has no ranges: give option = [low, high] or "
                         "option = {choices = [...]}")
    import numpy as np

    rng = np.random.default_rng(seed)
    draws: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, spec in ranges.items():
        u = (rng.permutation(n) + rng.random(n)) / n if method == "latin-hypercube" else rng.random(n)
        values = _from_unit(key, spec, u)
        for d, v in zip(draws, values):
            _argv_for(key, table[key], v, "sample")
            d[key] = v
    return draws


def _from_unit(key: str, spec: Any, u: Any) -> list[Any]:
    """Map draws ``u`` (n,) in [0, 1) onto a range ``[low, high]`` or ``{choices = [...]}``."""
    if isinstance(spec, dict) and set(spec) == {"choices"} and isinstance(spec["choices"], list) \
            and spec["choices"]:
        ch = spec["choices"]
        return [ch[min(int(x * len(ch)), len(ch) - 1)] for x in u]
    ok = (isinstance(spec, list) and len(spec) == 2
          and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in spec)
          and all(math.isfinite(x) for x in spec) and spec[0] < spec[1])
    if not ok:
        raise StudyError(f"[sample] {key} = {spec!r}: expected a range [low, high] with low < "
                         "high, or {choices = [...]}", key=key)
    lo, hi = spec
    if isinstance(lo, int) and isinstance(hi, int):
        return [min(lo + int(x * (hi - lo + 1)), hi) for x in u]
    return [float(f"{lo + x * (hi - lo):.6g}") for x in u]


def _combine(grid: Mapping[str, list[Any]], draws: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every grid combination, each with every draw."""
    combos = [dict(zip(grid, c)) for c in itertools.product(*grid.values())] if grid else [{}]
    return [{**c, **d} for c in combos for d in (draws or [{}])]


# --------------------------------------------------------------------------- variants
def _kit(kit: Any, command: str,
         commands: Mapping[str, CommandForm]) -> tuple[list[str], dict[str, Any] | None]:
    """``[kit]``: the options of ``checker-cad kit`` for every variant's pattern.json."""
    if kit is None:
        return [], None
    if not isinstance(kit, dict):
        raise StudyError(f"[kit] must be a table of `checker-cad kit` options, got {kit!r}")
    if command not in KIT_COMMANDS:
        raise StudyError(f"[kit] is for tile and optimize bases: `checker-cad {command}` writes "
                         "its own kit (give its kit options, e.g. thickness, gap, joint, sheet, "
                         "in [options] or vary them in [grid] / [sample])")
    form = commands["kit"]
    table = _option_table(form.parser, "kit")
    argv: list[str] = []
    for key in sorted(kit):
        _check_key(key, "kit", table, "kit")
        argv += _argv_for(key, table[key], kit[key], "kit")
    ns = _parse(form.parser, ["<pattern.json>", "--out", "<kit folder>", *argv], "[kit]")
    try:
        return argv, form.options_from_args(ns)
    except CheckerCadError as err:
        raise StudyError(f"[kit]: {err}") from err


def _variant(form: CommandForm, command: str, base_argv: list[str],
             table: Mapping[str, argparse.Action], values: dict[str, Any],
             varied: dict[str, Any], sha: str, index: int,
             kit_spec: tuple[list[str], set[str], CommandForm | None]) -> Variant:
    kit_argv, kit_keys, kit_form = kit_spec
    argv = list(base_argv)
    for key in sorted(k for k in values if k not in kit_keys):
        argv += _argv_for(key, table[key], values[key], "options")
    kit_kwargs = None
    mine = {k: v for k, v in values.items() if k in kit_keys}
    if mine and kit_form is not None:  # this variant's kit: [kit] and its own kit options
        for key in sorted(mine):
            kit_argv = kit_argv + _argv_for(key, table[key], mine[key], "options")
        ns = _parse(kit_form.parser, ["<pattern.json>", "--out", "<kit folder>", *kit_argv],
                    f"variant {index + 1} ({_label(varied)}) [kit]")
        kit_kwargs = kit_form.options_from_args(ns)
    ns = _parse(form.parser, argv + ["--out", "<variant folder>"],
                f"variant {index + 1} ({_label(varied)})")
    try:
        kwargs = form.options_from_args(ns)
    except CheckerCadError as err:
        raise StudyError(f"variant {index + 1} ({_label(varied)}): {err}") from err
    kwargs = {k: (str(v) if isinstance(v, Path) else v) for k, v in kwargs.items()}
    what = {"command": command, "argv": argv, "input": sha}
    if kit_argv:  # the kit's options too (a study without [kit] keeps its keys)
        what["kit"] = kit_argv
    data = json.dumps(what, sort_keys=True)
    return Variant(hashlib.sha256(data.encode()).hexdigest()[:12], dict(varied), argv, kwargs,
                   kit_kwargs)


def _parse(parser: argparse.ArgumentParser, argv: list[str], where: str) -> argparse.Namespace:
    """``parser.parse_args(argv)``, its errors raised as StudyError instead of exiting."""
    def fail(message: str) -> None:
        raise StudyError(f"{where}: {parser.prog}: {message}")

    previous = parser.__dict__.get("error")
    parser.error = fail  # type: ignore[method-assign]
    try:
        return parser.parse_args(argv)
    finally:
        if previous is None:
            del parser.error
        else:
            parser.error = previous  # type: ignore[method-assign]


def _label(params: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items()) or "the base"


def _unique(variants: list[Variant]) -> None:
    seen: dict[str, int] = {}
    for i, v in enumerate(variants):
        if v.key in seen:
            raise StudyError(f"variants {seen[v.key] + 1} ({_label(variants[seen[v.key]].params)}) "
                             f"and {i + 1} ({_label(v.params)}) are the same command line")
        seen[v.key] = i


def _report_table(report: Any, spec: StudySpec) -> None:
    if report is None:
        return
    if not isinstance(report, dict):
        raise StudyError(f"[report] must be a table, got {report!r}")
    _only(report, ("sort_by", "pareto"), "[report]", "keys")
    if "sort_by" in report:
        if report["sort_by"] not in FIGURES:
            raise StudyError(f"[report] sort_by = {report['sort_by']!r}: choose a figure: "
                             + ", ".join(FIGURES), key="sort_by", valid=FIGURES)
        spec.sort_by = report["sort_by"]
    if "pareto" in report:
        p = report["pareto"]
        if not (isinstance(p, list) and len(p) == 2 and all(x in FIGURES for x in p)):
            raise StudyError(f"[report] pareto = {p!r}: expected two figures of: "
                             + ", ".join(FIGURES), key="pareto", valid=FIGURES)
        spec.pareto = (p[0], p[1])
