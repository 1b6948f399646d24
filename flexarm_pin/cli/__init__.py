"""The ``flexarm`` command line: one subcommand per module of ``flexarm_pin.cli.commands``.

Each command module defines ``HELP`` (one line), ``configure(parser)`` and
``run(args) -> int``.  Errors a user can fix (bad input, a diverging run) are
``ValueError``/``SimulationDiverged``/``OSError``: they print one line on stderr
and exit 2, never a traceback.  An exception of the user's own code (``--controller``)
prints the user's traceback, then one line, and exits 1.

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
    "predict",
)  # fmt: skip


class UserError(Exception):
    """An error the user can fix; printed as one line."""


def _load(name: str):
    return importlib.import_module(f"flexarm_pin.cli.commands.{name}")


def build_parser() -> argparse.ArgumentParser:
    from flexarm_pin import __version__

    parser = argparse.ArgumentParser(prog="flexarm", description="Highly flexible planar multi-link arms on Pinocchio.")
    parser.add_argument("--version", action="version", version=f"flexarm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        mod = _load(name)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.configure(p)
        p.set_defaults(_run=mod.run)
    return parser


def _user_error_types() -> tuple[type[BaseException], ...]:
    """The exceptions printed as one line with exit 2: bad input, a diverging run, a file that cannot be
    read or written.  ``SimulationDiverged`` counts only once ``integrate`` is imported (nothing else
    raises it), so that a command that never simulates does not import the integrator to catch it."""
    integrate = sys.modules.get("flexarm_pin.simulation.integrate")
    diverged = () if integrate is None else (integrate.SimulationDiverged,)
    return (UserError, ValueError, OSError, *diverged)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)  # --version, --help and bad options exit here, having imported little
    from threadpoolctl import threadpool_limits

    from flexarm_pin.cli.commands.common import flush_notes
    from flexarm_pin.control.user_code import UserCodeError
    from flexarm_pin.core.provenance import set_command_line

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
    except UserCodeError as e:  # the user's own code: its traceback, then the one line
        print(e.traceback, end="", file=sys.stderr)
        print(f"flexarm {args.command}: error: {e}", file=sys.stderr)
        return 1
    except Exception as e:
        if not isinstance(e, _user_error_types()):
            raise
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"flexarm {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"flexarm {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:  # a command's notes (commands.common.add_note) once it succeeded; a failure's stderr is its one line
        flush_notes(print_them=ok)


if __name__ == "__main__":
    sys.exit(main())
