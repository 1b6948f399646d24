"""The ``flexarm`` command line: one subcommand per module of ``flexarm_pin.cli.commands``.

Each command module defines ``HELP`` (one line), ``configure(parser)`` and
``run(args) -> int``.  What ``main`` does with an exception (``flexarm_pin.errors``):

* ``ConfigError`` (bad input) or ``OSError`` (a file that cannot be read or written):
  one line on stderr, exit 2;
* Ctrl-C (``SimulationInterrupted``, or any ``KeyboardInterrupt``): one line, exit 130;
* an exception of the user's own code (``--controller``, ``UserCodeError``): the user's
  traceback, then one line, exit 1;
* any other ``FlexarmError`` (a run that diverged or stalled, a fit that failed): one line, exit 1;
* anything else is a bug: its traceback, as Python prints it.

Building the parser imports every command module, so their top level stays light
(``HELP``, ``configure`` with argparse and plain constants): a command imports what it
computes with inside ``run``, and ``flexarm --version``, ``--help`` and ``generate``
start without numba, scipy, matplotlib, Dask, meshcat or Pinocchio
(``tests/test_cli_startup.py``).
"""

from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS = (
    "generate", "show", "simulate", "paper", "view", "modes", "linearize", "validate", "sweep", "export", "plot", "identify",
    "fmu", "predict",
)  # fmt: skip


def _load(name: str):
    return importlib.import_module(f"flexarm_pin.cli.commands.{name}")


def build_parser() -> argparse.ArgumentParser:
    from flexarm_pin.core.version import __version__

    parser = argparse.ArgumentParser(prog="flexarm", description="Highly flexible planar multi-link arms on Pinocchio.")
    parser.add_argument("--version", action="version", version=f"flexarm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        mod = _load(name)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.configure(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)  # --version, --help and bad options exit here, having imported little
    from threadpoolctl import threadpool_limits

    from flexarm_pin.cli.commands.common import flush_notes
    from flexarm_pin.control.user_code import UserCodeError
    from flexarm_pin.core.provenance import set_command_line
    from flexarm_pin.errors import ConfigError, FlexarmError

    set_command_line(["flexarm", *(sys.argv[1:] if argv is None else argv)])
    flush_notes(print_them=False)
    ok = False
    try:
        # One BLAS thread: the matrices are small (at most a few hundred rows), and on a shared
        # 2-core machine a second thread mostly waits (a 396 x 396 eigenvalue problem: 0.05 s on
        # one thread, 0.3-3 s on two at a load of 3; benchmarks/optimize_paper.py).
        with threadpool_limits(limits=1, user_api="blas"):
            code = int(args._run(args) or 0)
        ok = code == 0
        return code
    except KeyboardInterrupt as e:  # SimulationInterrupted too; a command that saves what was computed says so itself
        print(f"flexarm {args.command}: {str(e) or 'interrupted'}", file=sys.stderr)
        return 130
    except UserCodeError as e:  # the user's own code: its traceback, then the one line
        print(e.traceback, end="", file=sys.stderr)
        print(f"flexarm {args.command}: error: {e}", file=sys.stderr)
        return 1
    except (OSError, FlexarmError) as e:  # ConfigError among them
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"flexarm {args.command}: error: {msg}", file=sys.stderr)
        return 2 if isinstance(e, (ConfigError, OSError)) else 1
    finally:  # a command's notes (commands.common.add_note) once it succeeded; a failure's stderr is its one line
        flush_notes(print_them=ok)


if __name__ == "__main__":
    sys.exit(main())
