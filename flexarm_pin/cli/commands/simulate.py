"""``flexarm simulate``: scenario TOML -> run npz."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

from flexarm_pin.cli.commands.common import add_note

if TYPE_CHECKING:
    from flexarm_pin.simulation.results import RunResult

HELP = "simulate a scenario (arm, inputs, [control], disturbances), optionally with your own controller, and save the run"


def configure(p) -> None:
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("-o", "--output", required=True, help="run file to write (.npz)")
    p.add_argument(
        "--controller",
        metavar="FILE.py:FUNCTION",
        help="your controller: FUNCTION(arm, scenario) returns u = c(t, q, v), added to the scenario's inputs",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")


class StderrProgress:
    """The progress line on stderr; ``end()`` closes it if it was drawn."""

    def __init__(self):
        self.drawn = False

    def __call__(self, t: float, duration: float) -> None:
        print(f"\r  t = {t:7.3f} / {duration:.3f} s", end="", file=sys.stderr, flush=True)
        self.drawn = True

    def end(self) -> None:
        if self.drawn:
            print(file=sys.stderr)


def closing_line(path, result: RunResult) -> str:
    """One line on what a run wrote: file (and its status unless "ok"), simulated time, steps, wall time, max tip error."""
    import numpy as np

    status = "" if result.status == "ok" else f" (partial: {result.status} at t = {result.t[-1]:.6g} s)"
    line = f"wrote {path}{status}: {result.t[-1]:.4g} s simulated in {result.n_steps} steps, {result.wall_time_s:.3g} s wall"
    if result.ends_desired is not None:
        line += f", max tip error {float(np.max(result.tip_error)):.3g} m"
    return line


def run(args) -> int:
    from flexarm_pin.config.files import load_scenario
    from flexarm_pin.config.scenario import run_scenario, scenario_arm
    from flexarm_pin.control.user_code import file_sha256, parse_spec, user_controller
    from flexarm_pin.errors import ConfigError, SimulationDiverged, SimulationInterrupted

    if not str(args.output).endswith(".npz"):
        raise ConfigError(f"output {args.output} must end in .npz (flexarm export converts a run to .mat or .csv)")
    sc = load_scenario(args.scenario)
    add_note(sc.arm_note)
    arm = scenario_arm(sc)
    meta: dict[str, Any] = {"scenario": str(args.scenario)}
    controller = None
    if args.controller is not None:
        controller = user_controller(args.controller, arm, sc)
        meta["controller"] = {"spec": args.controller, "sha256": file_sha256(parse_spec(args.controller)[0])}
    progress = None if args.quiet else StderrProgress()
    mode = sc.simulation.save
    try:
        result = run_scenario(sc, arm=arm, controller=controller, meta=meta, progress=progress)
    except (SimulationDiverged, SimulationInterrupted) as e:  # stalled too: the one partial output, saved and said so
        if progress is not None:
            progress.end()
        if e.result is None:
            raise
        e.result.save(args.output, mode=mode)
        print(closing_line(args.output, e.result))
        if isinstance(e, SimulationInterrupted):
            print(f"flexarm simulate: interrupted at t = {e.result.t[-1]:.3f} s; saved what was computed", file=sys.stderr)
            return 130
        print(f"flexarm simulate: {e}; saved the {len(e.result.t)} samples computed to {args.output}", file=sys.stderr)
        return 1
    if progress is not None:
        progress.end()
    result.save(args.output, mode=mode)
    print(closing_line(args.output, result))
    return 0
