"""The report of a paper case: its figures, the replay and ``report.md`` (our numbers beside the paper's)."""

from __future__ import annotations

import sys
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

from flexarm_pin.core import provenance
from flexarm_pin.core.fileio import write_text_atomic
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.report.runs import write_case_figures
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.studies.case_result import RUN_LABELS, CaseResult
from flexarm_pin.studies.paper import RUN_FILES, MessageProgress

STROBE = 8  # ghost shapes in the replay


def write_case_report(
    out_dir: Path, result: CaseResult, runs: dict[str, RunResult], *, arm: ArmModel, progress: MessageProgress, data=None
) -> None:
    """The figures, ``replay.html`` and ``report.md`` of a case whose runs are ``runs`` (open_loop, preshaped_pd, pd).

    The ``report`` of ``studies.paper.run_case``, as ``flexarm paper`` passes it.

    ``data``: a scratch Data of ``arm`` for the figures and the replay (one is built if omitted).
    """
    data = arm.create_data() if data is None else data
    with ThreadPoolExecutor(max_workers=1) as pool:
        server = _start_server(pool)  # meshcat's server process comes up (about 1 s) while the figures are drawn
        try:
            figures = write_case_figures(
                out_dir, open_loop=runs["open_loop"], preshaped_pd=runs["preshaped_pd"], pd=runs["pd"], arm=arm, data=data
            )
        except BaseException:
            _stop(server)
            raise
        replay = _write_replay(runs["preshaped_pd"], out_dir / "replay.html", progress, arm=arm, data=data, server=server)
    write_text_atomic(out_dir / "report.md", report_markdown(result, figures=figures, replay=replay))


def _start_server(pool: ThreadPoolExecutor) -> Future | None:
    """``replay.start_server`` on ``pool``; None without meshcat (``_write_replay`` then warns)."""
    try:
        from flexarm_pin.report.replay import start_server

        return start_server(pool)
    except ImportError:
        return None


def _stop(server: Future | None) -> None:
    """Stop the server process of a ``_start_server`` future, if it came up."""
    if server is not None and server.exception() is None:
        process, _ = server.result()
        process.kill()
        process.wait()


def _write_replay(run: RunResult, path: Path, say: MessageProgress, *, arm: ArmModel, data, server: Future | None) -> bool:
    say("writing the replay")
    try:
        from flexarm_pin.report.replay import write_html

        write_html(run, path, strobe=STROBE, arm=arm, data=data, server=None if server is None else server.result())
    except ImportError as e:  # the replay module, or meshcat, is missing
        print(f"warning: replay.html not written: {e}", file=sys.stderr)
        return False
    return True


def _arm_rods(segments: list[int]) -> str:
    """'2 links of 99 rods each' or '2 links of 99 and 50 rods'."""
    if len(set(segments)) == 1:
        return f"{len(segments)} links of {segments[0]} rods each"
    return f"{len(segments)} links of {', '.join(map(str, segments[:-1]))} and {segments[-1]} rods"


def _pct(x: float | None) -> str:
    assert x is not None  # the report is of a feasible case
    return f"{100.0 * x:.2f} %"


def _coefficient_table(title: str, rows, *, digits: int) -> list[str]:
    """Markdown rows of a coefficient table, one row per link."""
    width = len(rows[0])
    lines = [f"| {title} | " + " | ".join(f"a_{h}" for h in range(width)) + " |", "|---|" + "---|" * width]
    return lines + [f"| link {i} | " + " | ".join(f"{a:.{digits}g}" for a in row) + " |" for i, row in enumerate(rows, start=1)]


def _accuracy_lines(estimates: dict | None) -> list[str]:
    """The section on the closed loops' accuracy estimates (``run_case(check=True)``); none without them."""
    if estimates is None:
        return []
    lines = [
        "## Accuracy check",
        "",
        "Each closed loop repeated at settings 100 times tighter (`--check`); the largest link-end distance",
        "between the two, `accuracy_estimate_m`:",
        "",
        "| run | accuracy estimate |",
        "|---|---|",
    ]
    return [*lines, *(f"| {RUN_LABELS[name]} | {x:.3g} m |" for name, x in estimates.items()), ""]


def report_markdown(result: CaseResult, *, figures: dict[str, str], replay: bool) -> str:
    """``report.md``: our numbers beside the paper's (its 4.5 %, about 30 %, Tables 1 and 2)."""
    s = result
    assert s.paper is not None and s.zvd is not None and s.kd_pd is not None and s.provenance is not None  # a feasible case
    paper, zvd, case = s.paper, s.zvd, s.case
    table = "1" if case == "linear" else "2"
    opt = s.optimization
    lines = [
        f"# Paper case: {case} (t_f = {s.t_f:g} s, extended by {s.extension:g} s)",
        "",
        f"Arm: {_arm_rods(s.segments)}. Pre-shaping: {s.basis} basis, n_d = {s.degree}, "
        f"optimizer {s.optimizer} ({opt['status']}, {opt['iterations']} iterations, {opt['simulations']} simulations, "
        f"{opt['wall_time_s']:.1f} s). Whole case: {s.wall_time_s:.1f} s.",
        "",
        "## Maximum relative tip error, |tip - tip_d| / (l1 + l2)",
        "",
        "| run | ours | paper |",
        "|---|---|---|",
        f"| pre-shaped + PD (eq. 19), friction and cogging on | {_pct(s.max_rel_tip_error_preshaped_pd)} | "
        f"< {_pct(paper['max_rel_tip_error_preshaped_pd'])} |",
        f"| plain collocated PD, K_D = {tuple(s.kd_pd)} N m s | {_pct(s.max_rel_tip_error_pd)} | "
        f"about {_pct(paper['max_rel_tip_error_pd'])} (Fig. 8) |",
        f"| open loop: optimal torques alone, no disturbances | {_pct(s.max_rel_tip_error_open_loop)} | not reported |",
        f"| ZVD-shaped rigid torques and joint path + PD (eq. 19 gains), friction and cogging on; "
        f"shaper on {zvd['frequency_hz']:.3g} Hz, zeta = {zvd['damping_ratio']:.3g}, "
        f"delay {zvd['delay_s']:.3g} s, "
        f"run over [0, {zvd['duration_s']:.3g} s] | {_pct(s.max_rel_tip_error_zvd_pd)} | not in the paper |",
        "",
        f"Cost J (eq. 16, R = diag{tuple(s.weights)}, over [0, t_f + {s.extension:g} s]) of the open-loop run: {s.cost:.6g}.",
        "",
        *_accuracy_lines(s.accuracy_estimate_m),
        f"## Coefficients a_h^(i) ({s.coefficients_form}), and the paper's Table {table}",
        "",
        *_coefficient_table(f"ours, n_d = {s.degree}", s.coefficients, digits=6),
        "",
        *_coefficient_table(f"paper, Table {table}", paper["coefficients"], digits=5),
        "",
        "The coefficients are not expected to agree with the paper's. Where n_d differs from",
        "the paper's (6 linear, 8 parabolic) the tables cannot match term by term. Even at",
        "equal n_d the monomials t^h are nearly collinear on [0, t_f] (the Gram matrix of the",
        "windowed t^h has a condition number of 2e9 for n_d = 6 on [0, 1] s and 4e11 for n_d = 8",
        "on [0, 1.25] s), so very different coefficients give nearly the same torque. J also",
        "depends on the simulator (ours: Pinocchio, the paper's: Simulink), on details the paper",
        "leaves open (the friction stiffness, the length of the extension, the starting point",
        "of the search), and on the optimizer, and J has local minima. Compare the corrections",
        "as torques instead (reference_torques.png).",
        "",
        "## Figures",
        "",
    ]
    lines += [f"- `{name}`: {what}" for name, what in figures.items()]
    lines.append("- `replay.html`: replay of the pre-shaped + PD run" if replay else "- `replay.html`: not written (see the log)")
    lines += ["", "Runs: " + ", ".join(f"`{f}`" for f in RUN_FILES) + " (each with `ends_desired`).", ""]
    lines += provenance.markdown(s.provenance)
    return "\n".join(lines)
