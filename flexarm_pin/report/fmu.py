"""An arm file -> an FMI 2.0 co-simulation FMU (``flexarm fmu``), built with pythonfmu.

The FMU carries the arm file, the inputs and outputs chosen, and a one-line model class
(``SCRIPT``) over ``fmu_slave.ArmSlave``; it runs ``simulation.cosim.ArmCosimulation`` in the host's
Python, which must have flexarm_pin installed (docs/fmu.md).  pythonfmu is the optional extra
``.[fmu]``; it is imported only here, when an FMU is built.
"""

from __future__ import annotations

import json
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from flexarm_pin.config.files import read_arm_file
from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.core.fileio import write_bytes_atomic
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.cosim import check_inputs, output_names

MODEL_NAME = "FlexarmArm"  # the FMU's modelName and modelIdentifier (its binaries' name)
SCRIPT_MODULE = "flexarm_arm_fmu"  # the model class's module in the FMU's resources
ARM_FILE = "arm.toml"  # in the FMU's resources: the arm file, as given
CONFIG_FILE = "flexarm_fmu.json"  # in the FMU's resources: the inputs, the outputs, the site directories
# The model class's module.  pythonfmu's binary imports it once per process, then executes the text of
# each further FMU's copy in the first one's namespace (whose folder may be gone): the text reads no file.
SCRIPT = '''"""The model class of an FMU written by flexarm fmu: the arm of the arm file beside it."""

import site
import sys
from pathlib import Path

# the site directories of the Python that built the FMU, after the host's own: a host started outside
# that environment (Simulink, OpenModelica) still finds flexarm_pin and what it needs (docs/fmu.md)
for _directory in {site_dirs!r}:
    if _directory not in sys.path and Path(_directory).is_dir():
        site.addsitedir(_directory)

from flexarm_pin.report.fmu_slave import ArmSlave, hold_namespace  # noqa: E402

hold_namespace(globals())  # balances what pythonfmu's binary releases (flexarm_pin.report.fmu_slave.NAMESPACES)


class {model}(ArmSlave):
    """The arm of ``arm.toml`` in the FMU's resources (flexarm_pin.report.fmu_slave)."""
'''
INSTALL_HINT = "pythonfmu is not installed: pip install 'flexarm-pin[fmu]'"


def held_torque_table(t: np.ndarray, values: np.ndarray) -> TorqueTable:
    """The torque table of what an FMU does with torques set at the communication points t (K,), s:
    values[k] (K, N), N m, held over (t[k], t[k + 1]] (values[0] also at t[0]), the end of the step
    included.  ``flexarm simulate`` of it with fixed steps that end on the points runs the FMU's steps.

    A table interpolates linearly between rows: each value holds on for 1e-6 of a step after
    t[k + 1] (where a step ending at t[k + 1] may land by rounding) and ramps to the next within
    another 1e-6 of a step, in which no such step ends.
    """
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)
    margin = 1e-6 * float(np.min(np.diff(t)))
    times = np.concatenate([t[:1], np.column_stack([t[1:] + margin, t[1:] + 2 * margin]).ravel()])
    rows = np.concatenate([values[:1], np.column_stack([values[:-1], values[1:]]).reshape(-1, values.shape[1])])
    return TorqueTable(times, rows)


def site_dirs() -> list[str]:
    """The site directories of this Python (pure and platform libraries), where flexarm_pin and its
    dependencies are installed; the FMU adds them to the host's path (``SCRIPT``, which holds them)."""
    import sysconfig

    paths = sysconfig.get_paths()
    return list(dict.fromkeys(str(Path(paths[k]).resolve()) for k in ("purelib", "platlib")))


def select_outputs(available: Sequence[str], asked: Sequence[str] | None) -> list[str]:
    """The outputs ``asked`` (all of ``available`` if None), in the order asked; a ConfigError names an
    unknown or repeated one."""
    if asked is None:
        return list(available)
    if not asked:
        raise ConfigError("outputs: none asked for")
    seen: set[str] = set()
    for name in asked:
        if name not in available:
            raise ConfigError(f"unknown output {name!r}: this arm's outputs are {', '.join(available)}")
        if name in seen:
            raise ConfigError(f"output {name!r} asked for twice")
        seen.add(name)
    return list(asked)


def build_fmu(arm_path: str | Path, out: str | Path, *, inputs: str = "torques", outputs: Sequence[str] | None = None) -> Path:
    """Write the FMU of the arm file ``arm_path`` to ``out`` (.fmu), atomically; return ``out``.

    Parameters
    ----------
    arm_path : path
        An arm file (TOML, docs/formats.md), with its ``[sensors]``.
    out : path
        The FMU to write; must end in ``.fmu``.
    inputs : "torques" | "motor_angles"
        The FMU's inputs: ``tau_<i>`` (N m) or ``theta_<i>`` (rad), one per motor.
    outputs : sequence of str, optional
        Names from ``simulation.cosim.output_names`` (every one if omitted).

    Raises
    ------
    ConfigError
        A bad arm file, output name, inputs kind or file name; pythonfmu missing.
    OSError
        An arm file that cannot be read.
    """
    out = Path(out)
    if out.suffix.lower() != ".fmu":
        raise ConfigError(f"output {out} must end in .fmu")
    check_inputs(inputs)
    arm_path = Path(arm_path)
    if not arm_path.is_file():
        raise ConfigError(f"arm file {arm_path} does not exist")
    arm_file = read_arm_file(arm_path)
    arm = ArmModel.from_params(arm_file.arm)
    selected = select_outputs(output_names(arm, inputs), outputs)
    try:
        from pythonfmu import FmuBuilder
    except ImportError as e:
        raise ConfigError(INSTALL_HINT) from e
    with tempfile.TemporaryDirectory(prefix="flexarm_fmu_") as tmp:
        work = Path(tmp)
        (work / ARM_FILE).write_text(arm_path.read_text())
        config = {"inputs": inputs, "outputs": selected, "site_dirs": site_dirs()}
        (work / CONFIG_FILE).write_text(json.dumps(config, indent=1))
        script = work / f"{SCRIPT_MODULE}.py"
        script.write_text(SCRIPT.format(site_dirs=config["site_dirs"], model=MODEL_NAME))
        built = work / "build" / "arm.fmu"
        built.parent.mkdir()
        try:
            FmuBuilder.build_FMU(script, dest=built, project_files=[work / ARM_FILE, work / CONFIG_FILE])
        finally:  # pythonfmu leaves the script's folder on sys.path and its module imported
            sys.path[:] = [p for p in sys.path if p != str(work)]
            sys.modules.pop(SCRIPT_MODULE, None)
        write_bytes_atomic(out, built.read_bytes())
    return out
