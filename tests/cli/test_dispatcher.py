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
