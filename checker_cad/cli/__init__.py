"""The ``checker-cad`` command line.

Each sub-command lives in its own module ``checker_cad.cli.<name>`` that defines

* ``register(subparsers) -> argparse.ArgumentParser``: adds its parser (light imports only);
* ``run(args) -> int``: calls ONE pipeline function (heavy imports inside), prints its
  summary and returns the exit code (0 success, 1 targets missed).

:func:`main` maps every error to a :class:`~checker_cad.errors.CheckerCadError` and its exit
code (2 bad input or an output that cannot be written, 130 / 143 interrupted by SIGINT /
SIGTERM), with a one-line message and no traceback (``--debug``: with the traceback).

``main`` imports the modules lazily so that ``checker-cad --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import time
from typing import NoReturn, Sequence

__all__ = ["main", "build_parser"]

#: sub-command name -> module path
COMMANDS: dict[str, str] = {
    "demo": "checker_cad.cli.demo",
    "optimize": "checker_cad.cli.optimize",
    "tile": "checker_cad.cli.tile",
    "panelize": "checker_cad.cli.panelize",
    "kit": "checker_cad.cli.kit",
    "verify": "checker_cad.cli.verify",
    "study": "checker_cad.cli.study",
}


class _OneLineParser(argparse.ArgumentParser):
    """A parser whose usage errors are one line (the full usage is in ``--help``)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every available sub-command."""
    from checker_cad import __version__

    parser = _OneLineParser(
        prog="checker-cad",
        description="Checkerboard patterns with black rectangles: 2D tilings, freeform "
        "surfaces and fabrication panel kits.",
    )
    parser.add_argument("--version", action="version", version=f"checker_cad {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log diagnostics")
    parser.add_argument("--debug", action="store_true",
                        help="on an error, print the traceback too (accepted anywhere on the "
                        "command line)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:  # a sub-command that is not part of this build
            if err.name != module_name:
                raise
            continue
        sub_parser = module.register(sub)
        sub_parser.set_defaults(_run=module.run)
    return parser


#: the signals that interrupted the run (appended by :func:`_on_signal`)
_SIGNAL: list[int] = []


class _Signalled(KeyboardInterrupt):
    """Raised by :func:`_on_signal`. A subclass, because CPython marks a plain
    KeyboardInterrupt that escapes a nested ``exec`` (scipy's imports use one) as unhandled
    and then exits by SIGINT (130) whatever ``main`` returned."""


def _on_signal(signum: int, frame: object) -> None:
    """SIGINT / SIGTERM: remember the signal, then unwind (atomic writers remove their
    temporary files on the way out)."""
    _SIGNAL.append(signum)
    if len(_SIGNAL) == 1:  # a second signal while unwinding must not raise again
        raise _Signalled


def _install_signals() -> dict[int, object]:
    """Route SIGINT and SIGTERM to :func:`_on_signal`; returns the previous handlers."""
    import signal

    previous: dict[int, object] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, _on_signal)
        except ValueError:  # not in the main thread (embedded use)
            pass
    return previous


def _restore_signals(previous: dict[int, object]) -> None:
    import signal

    for sig, handler in previous.items():
        signal.signal(sig, handler)  # type: ignore[arg-type]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``checker-cad`` console script.

    Every failure ends as one line on stderr and an exit code (no traceback, unless
    ``--debug`` is given anywhere on the command line): 2 for a
    :class:`~checker_cad.errors.CheckerCadError` (bad input, an output that cannot be
    written), 130 / 143 when interrupted by SIGINT / SIGTERM.
    """
    from checker_cad.limits import process_started

    # --time-limit counts from the process's start when this is the program, else from now
    started = process_started() if argv is None else time.perf_counter()
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    del _SIGNAL[:]
    previous = _install_signals()
    command = "checker-cad"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        command = f"checker-cad {args.command}" if getattr(args, "command", None) else command
        logging.basicConfig(
            level=logging.INFO if args.verbose else logging.WARNING,
            format="%(levelname)s %(name)s: %(message)s",
        )
        if getattr(args, "_run", None) is None:
            parser.print_help()
            return 2
        args._started = started
        return _run(args, command)
    except BaseException as err:  # noqa: BLE001 - one line and an exit code, never a traceback
        if isinstance(err, SystemExit) and not _SIGNAL:
            raise  # argparse's exit (--help, a usage error)
        return _report(_as_error(err), command, debug)
    finally:
        _restore_signals(previous)


def _run(args: argparse.Namespace, command: str) -> int:
    """Run a sub-command with user-facing warnings (no source paths)."""
    import warnings

    def _show(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        # numpy's floating-point warnings are ours to fix: say where they came from
        where = (f" (at {_package_path(filename)}:{lineno})"
                 if issubclass(category, RuntimeWarning) and "checker_cad" in str(filename) else "")
        print(f"{command}: warning: {message}{where}", file=sys.stderr)

    previous_show = warnings.showwarning
    warnings.showwarning = _show
    try:
        return int(args._run(args) or 0)
    finally:
        warnings.showwarning = previous_show


def _as_error(err: BaseException) -> Exception:
    """Every failure as a :class:`~checker_cad.errors.CheckerCadError` carrying its evidence."""
    from checker_cad.errors import CheckerCadError, InternalError, InterruptedRunError, WriteError

    if _SIGNAL or isinstance(err, KeyboardInterrupt):
        # a signal during an import surfaces as "ImportError: initialization failed"
        signum = _SIGNAL[0] if _SIGNAL else 2
        name = {2: "SIGINT", 15: "SIGTERM"}.get(signum, f"signal {signum}")
        new: Exception = InterruptedRunError(f"interrupted by {name}; no partial file was left",
                                             signum=signum)
    elif isinstance(err, CheckerCadError):
        return err
    elif isinstance(err, OSError):
        where = err.filename if err.filename is not None else None
        new = WriteError(f"{err.strerror or err}" + (f": {where}" if where else ""),
                         path=where, errno=err.errno)
    else:
        new = InternalError(f"unexpected {type(err).__name__}: {err}{_where(err)} (a bug: run "
                            "with --debug for the traceback and report it with the input)",
                            original=err)
    new.__cause__ = err
    return new


def _package_path(filename: str) -> str:
    """``.../checker_cad/render/preview.py`` as ``checker_cad/render/preview.py``."""
    text = str(filename).replace("\\", "/")
    i = text.rfind("checker_cad/")
    return text[i:] if i >= 0 else text.rsplit("/", 1)[-1]


def _where(err: BaseException) -> str:
    """`` at checker_cad/x.py:12 in f``: the innermost frame of the package (not the CLI)
    that ``err`` passed through, or ``""``."""
    import os
    import traceback

    import checker_cad

    root = os.path.dirname(os.path.abspath(checker_cad.__file__))
    cli = os.path.join(root, "cli")
    frames = [f for f in traceback.extract_tb(err.__traceback__)
              if os.path.abspath(f.filename).startswith(root + os.sep)
              and not os.path.abspath(f.filename).startswith(cli + os.sep)]
    if not frames:
        return ""
    f = frames[-1]
    return f" at {_package_path(f.filename)}:{f.lineno} in {f.name}"


def _report(err: Exception, command: str, debug: bool) -> int:
    """Print the one-line message (and, with ``--debug``, the traceback); the exit code."""
    import traceback

    from checker_cad.errors import exit_code

    if debug:
        traceback.print_exception(err.__cause__ or err)
    text = " ".join(str(err).split())  # one line
    print(f"{command}: error: {text}", file=sys.stderr)
    return exit_code(err)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
