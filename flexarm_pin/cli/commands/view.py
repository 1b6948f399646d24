"""``flexarm view RUN.npz``: replay a run in meshcat in the browser, or write it as one HTML page.

Reads the run file only (its URDF is recorded in it); never simulates.
"""

from __future__ import annotations

import argparse
import signal
from pathlib import Path

from flexarm_pin.errors import ConfigError

HELP = "replay a run in the browser (meshcat), or write it as a self-contained HTML page"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run", metavar="RUN.npz", type=Path, help="a run, as written by flexarm simulate or paper")
    parser.add_argument(
        "--html", metavar="OUT.html", type=Path, help="write a self-contained page that opens offline; do not serve"
    )
    parser.add_argument("--strobe", metavar="K", type=int, default=0, help="overlay K evenly spaced ghost shapes")
    parser.add_argument("--speed", metavar="S", type=float, default=1.0, help="playback rate: 1 is real time (default)")
    parser.add_argument(
        "--no-wait",
        action="store_true",
        help="load the scene, print the URL and return at once (the server stops with the command; for scripts)",
    )


def run(args: argparse.Namespace) -> int:
    from flexarm_pin.report import replay
    from flexarm_pin.simulation.results import RunResult

    result = RunResult.load(args.run)
    try:
        if args.html is not None:
            replay.write_html(result, args.html, strobe=args.strobe, speed=args.speed)
            print(f"wrote {args.html}")
            return 0
        signal.signal(signal.SIGTERM, _interrupt)  # `kill` too stops the server, not only Ctrl-C
        with replay.meshcat_server() as vis:
            replay.build_scene(result, vis, strobe=args.strobe, speed=args.speed)
            print(f"replaying {args.run} at {vis.url()}", flush=True)
            if args.no_wait:
                return 0
            print("press Ctrl-C to stop", flush=True)
            try:
                code = vis.window.server_proc.wait()
            except KeyboardInterrupt:
                return 0
            raise ConfigError(f"the meshcat server stopped on its own (exit code {code})")
    except ImportError as e:
        raise ConfigError(str(e)) from e


def _interrupt(signum, frame):
    raise KeyboardInterrupt
