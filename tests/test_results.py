"""Run files in every save mode: what each keeps, what loads back, and what export, plot and view make of it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexarm_pin.cli import main
from flexarm_pin.control.trajectories import linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.report.export import csv_columns, read_arrays
from flexarm_pin.report.run_figures import link_deflections
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.results import SAVE_MODES, RunResult

EVERY_MODE = {"t", "tau", "ends", "ends_desired", "drive_torque", "root_moment", "deflection", "tip_acceleration", "urdf", "meta"}
KEYS = {"all": EVERY_MODE | {"q", "v", "z"}, "ends": EVERY_MODE | {"theta", "dtheta", "z"}, "signals": EVERY_MODE}


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return ArmModel.from_params(paper_arm(segments=5))


@pytest.fixture(scope="module")
def run(arm) -> RunResult:
    """0.3 s of a smooth torque with friction and cogging, with a desired path (the arm does not follow it)."""

    def torque(t, q, v):
        return np.array([2.0 * np.sin(np.pi * t / 0.3), 0.5 * np.sin(2 * np.pi * t / 0.3)])

    return simulate(
        arm, torque, duration=0.3, output_dt=0.005, disturbances=Disturbances.paper(), desired=linear_path.for_arm(arm)
    )


@pytest.fixture(scope="module")
def files(run, tmp_path_factory):
    out = tmp_path_factory.mktemp("modes")
    paths = {mode: out / f"{mode}.npz" for mode in SAVE_MODES}
    for mode, path in paths.items():
        run.save(path, mode=mode)
    return paths


@pytest.mark.parametrize("mode", SAVE_MODES)
def test_each_mode_keeps_its_arrays_and_records_itself(files, mode):
    with np.load(files[mode]) as f:
        assert set(f.files) == KEYS[mode]
        assert json.loads(str(f["meta"]))["save_mode"] == mode


def test_the_modes_drop_arrays_and_change_no_value(run, files, arm):
    full, ends, signals = (RunResult.load(files[m]) for m in SAVE_MODES)
    assert (full.save_mode, ends.save_mode, signals.save_mode) == SAVE_MODES
    np.testing.assert_array_equal(full.q, run.q)
    np.testing.assert_array_equal(full.v, run.v)
    for loaded in (full, ends, signals):
        for name in ("t", "u", "ends", "ends_desired", "drive_torque", "root_moment", "deflection", "tip_acceleration"):
            np.testing.assert_array_equal(getattr(loaded, name), getattr(run, name))
        assert loaded.status == "ok" and loaded.n_steps == run.n_steps
    assert ends.q is None and ends.v is None and signals.q is None and signals.z is None
    np.testing.assert_array_equal(ends.theta, run.q[:, arm.motor_v])  # the motor columns of q, exactly
    np.testing.assert_array_equal(ends.dtheta, run.v[:, arm.motor_v])
    np.testing.assert_array_equal(ends.z, run.z)
    for a, b in zip(ends.motor_states(arm), full.motor_states(arm), strict=True):
        np.testing.assert_array_equal(a, b)
    assert signals.motor_states(arm) is None
    sizes = [files[m].stat().st_size for m in SAVE_MODES]
    assert sizes[0] > sizes[1] > sizes[2]


def test_what_needs_every_joint_says_so(files):
    ends = RunResult.load(files["ends"])
    with pytest.raises(ValueError, match=r'^the replay needs every joint\'s angle, .*save = "ends".*save = "all"'):
        ends.joint_states("the replay")
    with pytest.raises(ValueError, match='cannot be saved with "all"'):
        ends.save(files["ends"].parent / "again.npz", mode="all")
    with pytest.raises(ValueError, match="save mode must be one of"):
        RunResult.load(files["all"]).save(files["all"].parent / "bad.npz", mode="some")
    ends.save(files["ends"].parent / "fewer.npz", mode="signals")  # fewer arrays is always possible
    assert RunResult.load(files["ends"].parent / "fewer.npz").save_mode == "signals"


def test_files_without_a_save_mode_hold_every_joint_and_a_missing_array_is_named(files, tmp_path):
    with np.load(files["all"]) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays["meta"]))
    del meta["save_mode"]  # as written before save modes
    np.savez_compressed(tmp_path / "old.npz", **{**arrays, "meta": np.array(json.dumps(meta))})
    assert RunResult.load(tmp_path / "old.npz").save_mode == "all"
    with np.load(files["ends"]) as f:
        arrays = {k: f[k] for k in f.files if k != "theta"}
    np.savez_compressed(tmp_path / "broken.npz", **arrays)
    with pytest.raises(ValueError, match=r"\(save_mode ends\) lacks theta"):
        RunResult.load(tmp_path / "broken.npz")


def test_export_of_each_mode_has_the_columns_its_file_allows(files, tmp_path):
    tables = {mode: csv_columns(read_arrays(files[mode])) for mode in SAVE_MODES}
    names_all, table_all = tables["all"]
    for mode in ("ends", "signals"):
        names, table = tables[mode]
        for j, name in enumerate(names):  # every column of a reduced file is the full file's column
            np.testing.assert_array_equal(table[:, j], table_all[:, names_all.index(name)])
    assert tables["ends"][0] == names_all  # the motors' columns come from theta, dtheta
    dropped = set(names_all) - set(tables["signals"][0])
    motor_columns = (("theta", "rad"), ("dtheta", "rad_s"), ("tau_f", "Nm"))
    assert dropped == {f"{stem}_{i}_{unit}" for stem, unit in motor_columns for i in (1, 2)}
    for mode in SAVE_MODES:
        assert main(["export", str(files[mode]), "-o", str(tmp_path / f"{mode}.mat")]) == 0


def test_the_deflection_signal_is_the_deflection_of_the_joints(run, arm):
    """What the deflections figure draws for a file without joints is what it draws from them."""
    np.testing.assert_allclose(run.deflection, link_deflections(arm, run.q, run.ends), rtol=0, atol=1e-14)


@pytest.mark.parametrize("mode", SAVE_MODES)
def test_plot_draws_every_mode(files, mode, tmp_path, capsys):
    assert main(["plot", str(files[mode]), "-o", str(tmp_path / "fig")]) == 0
    written = {p.name for p in (tmp_path / "fig").iterdir()}
    out = capsys.readouterr().out
    base = {"tip_path.png", "stroboscopic.png", "deflections.png", "torques.png"}
    base |= {"drive_torque.png", "root_moment.png", "tip_acceleration.png"}  # every mode keeps the signals
    if mode == "all":
        assert written == base | {"motor_angles.png"} and "save =" not in out
    elif mode == "ends":
        assert written == base | {"motor_angles.png"} and "stroboscopic.png drawn as straight link chords" in out
    else:
        assert written == base and "motor_angles.png left out (no motor angles)" in out


@pytest.mark.parametrize("mode", SAVE_MODES)
def test_plot_draws_each_time_series_the_file_holds(files, mode, tmp_path, capsys):
    """A file without tip_acceleration and with a further sensor column: a figure for the sensor, none
    for the absent signal, and the closing line lists what was written."""
    with np.load(files[mode]) as f:
        arrays = {k: f[k] for k in f.files if k != "tip_acceleration"}
    meta = json.loads(str(arrays["meta"]))
    arrays["meta"] = np.array(json.dumps({**meta, "units": {"sensor_gauge": "V"}}))
    arrays["sensor_gauge"] = np.sin(arrays["t"])
    arrays["sensor_pair"] = np.stack([arrays["t"], -arrays["t"]], axis=1)
    edited = tmp_path / "edited.npz"
    np.savez(edited, **arrays)
    assert main(["plot", str(edited), "-o", str(tmp_path / "fig")]) == 0
    written = {p.name for p in (tmp_path / "fig").iterdir()}
    line = capsys.readouterr().out.strip()
    assert {"drive_torque.png", "root_moment.png", "sensor_gauge.png", "sensor_pair.png"} <= written
    assert "tip_acceleration.png" not in written
    assert not {"q.png", "v.png", "z.png", "theta.png", "dtheta.png", "tau.png", "t.png", "ends.png"} & written
    assert line.startswith(f"wrote {len(written)} figures") and all(name in line for name in written)


def test_signal_figures_carry_units(run):
    """The y axis names the signal's unit: the sensors' own, a unit the run records, or says it has none."""
    from flexarm_pin.report.run_figures import plot_signal

    def ylabel(name, x, meta):
        return plot_signal(run.replace(meta=meta), name, x).axes[0].get_ylabel()

    assert ylabel("root_moment", run.root_moment, {}) == "root_moment [N m]"
    assert ylabel("tip_acceleration", run.tip_acceleration, {}) == "tip_acceleration [m/s^2]"
    assert ylabel("drive_torque", run.drive_torque, {}) == "drive_torque [N m]"
    assert ylabel("sensor_gauge", run.t, {"units": {"sensor_gauge": "V"}}) == "sensor_gauge [V]"
    assert ylabel("sensor_gauge", run.t, {}) == "sensor_gauge [unit not recorded]"


@pytest.mark.parametrize("mode", ("ends", "signals"))
def test_view_of_a_file_without_every_joint_refuses_in_one_line(files, mode, tmp_path, capsys):
    page = tmp_path / "replay.html"
    assert main(["view", str(files[mode]), "--html", str(page)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f'save = "{mode}"' in err[0] and 'save = "all"' in err[0], err
    assert not page.exists()


def test_simulate_saves_the_scenarios_mode(tmp_path, capsys):
    (tmp_path / "sc.toml").write_text(
        "[arm]\n[[arm.links]]\nsegments = 3\n[[arm.links]]\nsegments = 3\n"
        '[simulation]\nduration = 0.05\noutput_dt = 0.01\nsave = "ends"\n'
    )
    assert main(["simulate", str(tmp_path / "sc.toml"), "-o", str(tmp_path / "run.npz"), "--quiet"]) == 0
    run = RunResult.load(tmp_path / "run.npz")
    assert run.save_mode == "ends" and run.q is None and run.theta.shape == (6, 2)
    assert run.meta["simulation"]["save"] == "ends"
    (tmp_path / "sc.toml").write_text('[simulation]\nsave = "joints"\n')
    assert main(["simulate", str(tmp_path / "sc.toml"), "-o", str(tmp_path / "bad.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "simulation.save must be one of 'all', 'ends', 'signals'" in err[0]
    assert not (tmp_path / "bad.npz").exists()


def test_root_strain_figure_is_the_moment_over_the_section(run, arm, tmp_path):
    """With the links' parameters recorded, root_strain.png draws M (thickness / 2) / EI per link, in 1e-6;
    without them (a bare run) there is none."""
    import dataclasses

    from flexarm_pin.report.run_figures import link_sections, plot_root_strain, write_run_figures

    params = paper_arm(segments=5)
    recorded = run.replace(meta={**run.meta, "arm": dataclasses.asdict(params)})
    sections = link_sections(recorded)
    assert sections == [(link.EI, link.thickness) for link in params.links]
    lines = plot_root_strain(recorded, sections).axes[0].lines
    for i, link in enumerate(params.links):
        expected = 1e6 * run.root_moment[:, i] * link.thickness / 2 / link.EI
        np.testing.assert_allclose(lines[i].get_ydata(), expected, rtol=1e-12, atol=0)
    assert "root_strain.png" in write_run_figures(recorded, tmp_path / "with")
    assert "root_strain.png" not in write_run_figures(run, tmp_path / "without")
