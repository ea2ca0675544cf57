"""The ``checker-cad`` command line.

Each sub-command lives in its own module ``checker_cad.cli.<name>`` that defines

* ``register(subparsers) -> argparse.ArgumentParser``: adds its parser (light imports only);
* ``run(args) -> int``: calls ONE pipeline function (heavy imports inside), prints its
  summary and returns the exit code (0 success, 1 targets missed).

:func:`main` maps errors to exit code 2 (bad input), with a one-line message and no traceback.

``main`` imports the modules lazily so that ``checker-cad --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import Sequence

__all__ = ["main", "build_parser"]

#: sub-command name -> module path
COMMANDS: dict[str, str] = {
    "demo": "checker_cad.cli.demo",
    "optimize": "checker_cad.cli.optimize",
    "tile": "checker_cad.cli.tile",
    "panelize": "checker_cad.cli.panelize",
    "kit": "checker_cad.cli.kit",
    "verify": "checker_cad.cli.verify",
}


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every available sub-command."""
    from checker_cad import __version__

    parser = argparse.ArgumentParser(
        prog="checker-cad",
        description="Checkerboard patterns with black rectangles: 2D tilings, freeform "
        "surfaces and fabrication panel kits.",
    )
    parser.add_argument("--version", action="version", version=f"checker_cad {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log diagnostics")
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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``checker-cad`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 2
    from checker_cad.errors import CheckerCadError

    import signal
    import warnings

    def _show(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        # user-facing warnings without source paths: "checker-cad CMD: warning: ..."
        print(f"checker-cad {args.command}: warning: {message}", file=sys.stderr)

    previous_show = warnings.showwarning
    warnings.showwarning = _show

    def _terminate(signum: int, frame: object) -> None:
        # turn SIGTERM into SystemExit so atomic writers remove their temporary files
        raise SystemExit(128 + signum)

    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not in the main thread (embedded use)
        previous = None
    try:
        return int(args._run(args) or 0)
    except CheckerCadError as err:
        print(f"checker-cad {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("checker-cad: interrupted", file=sys.stderr)
        return 130
    except OSError as err:  # a file that cannot be read or written
        print(f"checker-cad {args.command}: error: {err}", file=sys.stderr)
        return 2
    except Exception as err:  # noqa: BLE001 - never a traceback for a user; -v logs it
        logging.getLogger("checker_cad.cli").info("unexpected error", exc_info=True)
        print(f"checker-cad {args.command}: error: unexpected {type(err).__name__}: {err} "
              "(run with -v for the traceback)", file=sys.stderr)
        return 2
    finally:
        warnings.showwarning = previous_show
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
