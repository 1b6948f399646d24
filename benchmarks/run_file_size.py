"""Size of a run file in each save mode (``[simulation] save``), on the paper's arm.

Simulates once the scenario of the paper's 2 x 99 arm at the default settings (1.5 s, 1 ms
samples) driven by the rigid torques tau_0 of the straight-line case (``[control] feedforward =
"rigid"`` on its ``[trajectory]``), friction and cogging on, then saves that one run in every
mode and prints, per mode: the file's size in bytes, MB per simulated second, the size of a
150 s run at that rate, and the ratio to "all"; beside them, for the choice of the format, "all"
written uncompressed (``np.savez``) and the wall time of each save.  Sizes are counts of bytes:
they do not depend on the machine's load.

    python benchmarks/run_file_size.py [--segments 99] [--duration 1.5]
"""

from __future__ import annotations

import argparse
import io
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from flexarm_pin.config.files import scenario_from_dict
from flexarm_pin.config.scenario import run_scenario
from flexarm_pin.simulation.results import SAVE_MODES, RunResult

LONG_RUN_S = 150.0  # s, the long run the sizes are scaled to


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=99, help="rods per link (default 99, the paper's)")
    parser.add_argument("--duration", type=float, default=1.5, help="simulated time, s (default 1.5)")
    args = parser.parse_args()

    scenario = scenario_from_dict(
        {
            "arm": {"links": [{"segments": args.segments}, {"segments": args.segments}]},
            "simulation": {"duration": args.duration},
            "disturbances": {"friction": True, "cogging": True},
            "trajectory": {"kind": "linear"},
            "control": {"feedforward": "rigid"},
        },
        Path("."),
    )
    wall = time.perf_counter()
    run = run_scenario(scenario)
    wall = time.perf_counter() - wall
    k, nv = len(run.t), run.joint_states("the joint count")[0].shape[1]
    simulated = float(run.t[-1])
    print(f"paper arm 2 x {args.segments} ({nv} joints), {simulated:g} s at 1 ms ({k} samples), friction and cogging")
    print(f"simulated in {wall:.1f} s wall, {run.n_steps} steps")
    print(f"{'mode':10s} {'bytes':>12s} {'MB/sim s':>9s} {f'MB/{LONG_RUN_S:g} s':>10s} {'ratio':>7s} {'save s':>7s}  arrays")
    with tempfile.TemporaryDirectory() as tmp:
        sizes = {}
        for mode in SAVE_MODES:
            path = Path(tmp) / f"{mode}.npz"
            t0 = time.perf_counter()
            run.save(path, mode=mode)
            seconds = time.perf_counter() - t0
            sizes[mode] = path.stat().st_size
            with np.load(path) as f:
                names = sorted(f.files)
                assert json.loads(str(f["meta"]))["save_mode"] == mode
            loaded = RunResult.load(path)  # every mode loads back
            assert loaded.save_mode == mode and np.array_equal(loaded.ends, run.ends)
            _row(mode, sizes[mode], sizes["all"], simulated, seconds, ", ".join(n for n in names if n not in ("meta", "urdf")))
        with np.load(Path(tmp) / "all.npz") as f:
            arrays = {name: f[name] for name in f.files}
        buf = io.BytesIO()
        t0 = time.perf_counter()
        np.savez(buf, **arrays)
        _row("all, raw", buf.getbuffer().nbytes, sizes["all"], simulated, time.perf_counter() - t0, "np.savez, uncompressed")


def _row(label: str, size: int, all_size: int, simulated: float, seconds: float, what: str) -> None:
    per_s = size / 1e6 / simulated
    print(f"{label:10s} {size:12d} {per_s:9.4f} {per_s * LONG_RUN_S:10.2f} {size / all_size:7.4f} {seconds:7.3f}  {what}")


if __name__ == "__main__":
    main()
