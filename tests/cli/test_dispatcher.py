"""The ``checker-cad`` dispatcher: help, unknown commands, errors and signals."""

import os
import signal
import subprocess
import sys
import textwrap
import time

from checker_cad.cli import build_parser, main


def test_every_command_is_registered():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"demo", "optimize", "tile", "panelize"} <= set(sub.choices)


def test_no_command_prints_help_and_returns_2(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().out


def test_sigterm_removes_temporary_files(tmp_path):
    # a writer killed by SIGTERM inside atomic_path must leave neither the target nor its temp file
    script = textwrap.dedent(
        f"""
        import sys, time
        from checker_cad.cli import main
        import checker_cad.cli as cli

        def slow(args):
            from checker_cad.io.atomic import atomic_path
            with atomic_path({str(tmp_path / 'out.step')!r}) as tmp:
                tmp.write_text('partial')
                print('ready', flush=True)
                time.sleep(30)
            return 0

        class Fake:
            @staticmethod
            def register(sub):
                return sub.add_parser('slow')
            run = staticmethod(slow)

        sys.modules['checker_cad.cli.slowcmd'] = Fake
        cli.COMMANDS['slow'] = 'checker_cad.cli.slowcmd'
        sys.exit(main(['slow']))
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    os.kill(proc.pid, signal.SIGTERM)
    rc = proc.wait(timeout=30)
    assert rc == 128 + signal.SIGTERM
    time.sleep(0.1)
    assert list(tmp_path.iterdir()) == []


def test_shared_argument_types():
    import argparse

    import pytest

    from checker_cad.cli._args import non_negative, open_unit, positive_float, positive_int

    assert positive_float("2.5") == 2.5 and positive_int("3") == 3 and non_negative("0") == 0.0
    assert open_unit("0.25") == 0.25
    for fn, bad in [(positive_float, "0"), (positive_float, "inf"), (positive_int, "0"),
                    (positive_int, "1.5"), (non_negative, "-1"), (non_negative, "nan"),
                    (open_unit, "1"), (open_unit, "x")]:
        with pytest.raises(argparse.ArgumentTypeError):
            fn(bad)


def test_warnings_are_printed_without_source_paths(tmp_path, capsys):
    # a non-bipartite control mesh warns (lambda falls back to 1/2): the CLI shows it plainly
    from checker_cad.io import write_obj
    from checker_cad.mesh.primitives import torus

    src = tmp_path / "odd.obj"
    write_obj(src, torus(5, 4))
    code = main(["optimize", str(src), "--out", str(tmp_path / "o"), "--lambda", "0.3", "--no-progress"])
    err = capsys.readouterr().err
    assert code in (0, 1)
    assert "checker-cad optimize: warning:" in err and "not bipartite" in err
    assert ".py:" not in err
