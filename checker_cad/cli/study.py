"""``checker-cad study``: a parametric study of one base design on Dask.

Parses the arguments, reads the spec with the commands' own parsers (:func:`load_spec`),
calls :func:`checker_cad.pipeline.study.run_study` with a progress bar on stderr, and prints
the summary. Exit code 0 when every variant is ok, 1 when one missed its targets, failed or
was lost (re-run to resume), 2 on a bad spec, folder or scheduler.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from checker_cad.cli._args import positive_int

__all__ = ["command_forms", "load_spec", "register", "run"]

#: the commands a study can vary (their parsers check the spec)
STUDY_COMMANDS = ("tile", "panelize", "optimize", "demo")


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``study`` parser (light imports only)."""
    p = subparsers.add_parser(
        "study",
        help="run a parametric study (grid or sample of a command's options) on Dask",
        description="Run every variant of SPEC.toml (a base design; [grid] lists, [sample] "
        "ranges, [options]; keys are the command's own long options with underscores) as a "
        "Dask task writing its own folder under --out, then results.parquet, results.csv, "
        "contact_sheet.png and pareto.png. Re-running skips finished variants.",
    )
    p.add_argument("spec", type=Path, metavar="SPEC.toml", help="the study spec")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="study folder")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                   help="a running Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=positive_int, default=2, metavar="N",
                   help="local cluster worker processes, one thread each (default 2)")
    p.add_argument("--force", action="store_true",
                   help="replace another study's results in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def command_forms() -> dict[str, Any]:
    """The study commands' parsers and ``options_from_args`` (fresh parsers, light imports)."""
    import importlib

    from checker_cad.cli import COMMANDS
    from checker_cad.pipeline.study_spec import CommandForm

    sub = argparse.ArgumentParser(prog="checker-cad").add_subparsers()
    forms = {}
    for name in STUDY_COMMANDS:
        module = importlib.import_module(COMMANDS[name])
        forms[name] = CommandForm(module.register(sub), module.options_from_args)
    if "kit" in COMMANDS:  # [kit]: the options of `checker-cad kit`
        module = importlib.import_module(COMMANDS["kit"])
        forms["kit"] = CommandForm(module.register(sub), _kit_options)
    return forms


def _kit_options(args: argparse.Namespace) -> dict[str, Any]:
    """The keywords of :func:`checker_cad.pipeline.kit.kit_from_pattern`, as ``checker-cad
    kit``'s ``run`` passes them."""
    from checker_cad.cli import kit

    kw = {"thickness": args.thickness, "gap": args.gap, "density": args.density,
          "units": args.units, "max_quads": args.max_quads, "time_limit": args.time_limit}
    if hasattr(kit, "fabrication_options"):
        kw["options"] = kit.fabrication_options(args)
    return kw


def load_spec(source: Any, **kw: Any) -> Any:
    """:func:`checker_cad.pipeline.study_spec.load_spec` with the CLI's parsers."""
    from checker_cad.pipeline.study_spec import load_spec as load

    return load(source, command_forms(), **kw)


def run(args: argparse.Namespace) -> int:
    """Run the study; 0 when every variant is ok."""
    import logging

    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from checker_cad.pipeline.study import run_study

    spec = load_spec(args.spec)
    if not getattr(args, "verbose", False):  # Dask's own chatter; our lines say what matters
        import os

        os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "error")  # read when dask loads
        logging.getLogger("distributed").setLevel(logging.ERROR)
    console = Console(stderr=True)
    progress = Progress(TextColumn("study"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                        TextColumn("ETA"), TimeRemainingColumn(), console=console,
                        disable=args.no_progress)
    shown: dict[str, Any] = {}

    def on_progress(s: dict[str, Any]) -> None:
        if s["dashboard"] and "dash" not in shown:
            shown["dash"] = console.print(f"Dask dashboard: {s['dashboard']}")
        info = f"{s['failed']} failed, {s['running']} running, {s['skipped']} skipped"
        if "task" not in shown:
            shown["task"] = progress.add_task("study", total=s["total"] - s["skipped"], info=info)
        progress.update(shown["task"], completed=s["done"], info=info)

    print(f"checker-cad study: {len(spec.variants)} variants of `checker-cad {spec.command}` "
          f"on {spec.base_kind} {spec.base}")
    with progress:
        report = run_study(spec, out=args.out, workers=args.workers, scheduler=args.scheduler,
                           force=args.force, on_progress=on_progress)
    r = report.to_json()
    counts = ", ".join(f"{n} {k}" for k, n in sorted(r["counts"].items())) or "no rows"
    print(f"  variants       {r['total']}: {counts}; {r['skipped']} finished earlier (skipped)")
    if r["lost"]:
        print(f"  LOST           {len(r['lost'])} variants (a worker or the scheduler died): "
              "run the same command again to resume")
    print(f"  files          {', '.join(r['files'])} in {args.out}")
    print(f"  time           {r['seconds']:.1f} s")
    return 0 if report.success else 1
