"""Wall time of starting ``flexarm``: --version, --help and generate, against a bare interpreter.

Each case is a fresh process; the cases run interleaved, ``--runs`` rounds in a rotating
order, so that the machine's load weighs on all alike.  Prints, per case, the median wall
time, the fastest, and the median excess over ``python -c pass`` in the same round (what
the case itself costs), with the load average before and after.  ``import numpy`` and
``import pinocchio`` are there for scale: what a command pays once it computes anything.

    python benchmarks/cli_startup.py [--runs 15]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SMALL_ARM = "[[links]]\nsegments = 5\n[[links]]\nsegments = 4\n"


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def flexarm_command() -> list[str]:
    """The ``flexarm`` script beside this interpreter, else on the PATH, else ``python -m flexarm_pin.cli``."""
    script = Path(sys.executable).with_name("flexarm")
    if script.exists():
        return [str(script)]
    found = shutil.which("flexarm")
    return [found] if found else [sys.executable, "-m", "flexarm_pin.cli"]


def wall(cmd: list[str], cwd: Path) -> float:
    """Wall time of one run of ``cmd``, s (it must succeed)."""
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=15, help="rounds; every case runs once per round (default 15)")
    args = p.parse_args(argv)
    py, flexarm = [sys.executable], flexarm_command()
    cases = {
        "python -c pass": [*py, "-c", "pass"],
        'python -c "import flexarm_pin"': [*py, "-c", "import flexarm_pin"],
        'python -c "import numpy"': [*py, "-c", "import numpy"],
        'python -c "import pinocchio"': [*py, "-c", "import pinocchio"],
        "flexarm --version": [*flexarm, "--version"],
        "flexarm --help": [*flexarm, "--help"],
        "flexarm generate -o tmp.urdf": [*flexarm, "generate", "-o", "tmp.urdf"],
        "flexarm generate small.toml -o small.urdf": [*flexarm, "generate", "small.toml", "-o", "small.urdf"],
    }
    names = list(cases)
    print(f"{args.runs} rounds, {' '.join(flexarm)}, cores {os.cpu_count()}; before: {load()}", flush=True)
    walls: dict[str, list[float]] = {name: [] for name in names}
    excess: dict[str, list[float]] = {name: [] for name in names}
    with tempfile.TemporaryDirectory(prefix="flexarm-startup-") as tmp:
        cwd = Path(tmp)
        (cwd / "small.toml").write_text(SMALL_ARM)
        for name in names:  # warm the file cache and the bytecode once, outside the figures
            wall(cases[name], cwd)
        for k in range(args.runs):
            order = names[k % len(names) :] + names[: k % len(names)]
            this_round = {name: wall(cases[name], cwd) for name in order}
            for name in names:
                walls[name].append(this_round[name])
                excess[name].append(this_round[name] - this_round["python -c pass"])
    width = max(map(len, names))
    print(f"{'':{width}}  median    fastest   excess over python -c pass (median of rounds)")
    for name in names:
        extra = "" if name == "python -c pass" else f"{1e3 * statistics.median(excess[name]):7.0f} ms"
        print(f"{name:{width}}  {1e3 * statistics.median(walls[name]):5.0f} ms  {1e3 * min(walls[name]):5.0f} ms  {extra}")
    print(f"after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
