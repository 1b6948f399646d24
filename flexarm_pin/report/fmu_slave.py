"""The FMU's model class: FMI 2.0 co-simulation through ``pythonfmu`` around ``simulation.cosim.ArmCosimulation``.

An FMU built by ``fmu.build_fmu`` holds, in its ``resources/``, a one-line subclass of
``ArmSlave`` (``fmu.SCRIPT``), the arm file (``fmu.ARM_FILE``) and its settings
(``fmu.CONFIG_FILE``: the inputs and the outputs chosen).  The host's Python runs this module:
it must have flexarm_pin installed (and pythonfmu, which the FMU also carries).

Variables (docs/fmu.md): the inputs ``tau_<i>`` or ``theta_<i>``; the outputs of
``simulation.cosim.output_names`` chosen at the build; the parameters, fixed once the FMU is initialized,
named as the scenario keys they stand for: ``friction``, ``friction_stiffness``,
``static_torque``, ``coulomb_torque``, ``stribeck_velocity``, ``cogging``, ``cogging_amplitude``,
``cogging_poles``, ``cogging_coefficients_<k>`` ([disturbances]) and ``tol``, ``dt``, ``order``
([simulation]; ``tol = 0`` fixed steps of ``dt``, ``order = 0`` the integrator's default), and
``restart_at_jumps`` (``simulation.cosim.ArmCosimulation``).
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from flexarm_pin.config.files import disturbances_from_dict, read_arm_file, stepping_from_options
from flexarm_pin.errors import SimulationDiverged
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.sensors import units
from flexarm_pin.model.torques import CoggingParams, FrictionParams
from flexarm_pin.report.fmu import ARM_FILE, CONFIG_FILE
from flexarm_pin.simulation.cosim import ArmCosimulation, input_names
from flexarm_pin.simulation.stepping import DEFAULT_DT, DEFAULT_TOL

COMMUNICATION_STEP = 1e-3  # s, the default experiment's step
# pythonfmu's binary (0.6.9 to 0.7.0) releases, each time it instantiates an FMU, a reference to the
# model module's namespace that it does not own (findClass: Py_DECREF of PyModule_GetDict's borrowed
# reference): the namespace is freed under the module, and the next instance in the same process
# fails ("module has no attribute ..."), or worse.  The model module keeps one reference when it is
# imported (``hold_namespace``), and each instance one more: every release is balanced.
NAMESPACES: list[dict] = []


def hold_namespace(namespace: dict) -> None:
    """Keep a reference to a model module's namespace (``NAMESPACES``)."""
    NAMESPACES.append(namespace)


FRICTION = asdict(FrictionParams())
COGGING = asdict(CoggingParams())
# name -> (default, description); the FMU's parameters, named as the scenario keys
REAL_PARAMETERS = {
    "friction_stiffness": (FRICTION["stiffness"], "N m/rad, k_f of eq. 14"),
    "static_torque": (FRICTION["static_torque"], "N m, tau_S of eq. 14"),
    "coulomb_torque": (FRICTION["coulomb_torque"], "N m, tau_C of eq. 14"),
    "stribeck_velocity": (FRICTION["stribeck_velocity"], "rad/s, nu_s of eq. 14"),
    "cogging_amplitude": (COGGING["amplitude"], "N m, T_cg of eq. 15"),
    **{f"cogging_coefficients_{k}": (b, f"B_{k} of eq. 15") for k, b in enumerate(COGGING["coefficients"], start=1)},
    "tol": (DEFAULT_TOL, "m, local tip error per step of the adaptive integrator; 0: fixed steps of dt"),
    "dt": (DEFAULT_DT, "s, largest adaptive step, or the fixed step when tol = 0"),
}
INTEGER_PARAMETERS = {
    "cogging_poles": (COGGING["poles"], "n_p of eq. 15"),
    "order": (0, "BDF order 1-3; 0: the integrator's default (3 adaptive on a damped arm, else 2)"),
}
BOOLEAN_PARAMETERS = {
    "friction": (False, "motor friction, eq. 14"),
    "cogging": (False, "motor cogging, eq. 15"),
    "restart_at_jumps": (True, "adaptive steps: restart the integrator's history where a torque input changed; false: continue"),
}
# unit of each output or input, by its name without the motor number
UNITS = {
    "theta": "rad", "omega": "rad/s", "root_moment": "N m", "drive_torque": "N m", "end_x": "m", "end_y": "m",
    "tip_x": "m", "tip_y": "m", "tau": "N m",
}  # fmt: skip


def describe(name: str, sensor_units: dict[str, str]) -> str:
    """A variable's description: its unit (a sensor's from ``instruments.units``, keyed ``sensor_<name>``)."""
    if name.startswith("sensor_"):
        return next((u for k, u in sensor_units.items() if name == k or name.startswith(f"{k}_")), "")
    stem = name.rsplit("_", 1)[0] if name[-1].isdigit() else name
    return UNITS.get(stem, "")


class ArmSlave(Fmi2Slave):
    """The arm as an FMI 2.0 co-simulation slave (module docstring)."""

    author = "flexarm_pin"
    description = "Highly flexible planar multi-link arm (flexarm_pin): Pinocchio dynamics, IMEX-BDF integrator"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        module = sys.modules.get(type(self).__module__)
        if module is not None:
            hold_namespace(vars(module))
        resources = Path(self.resources)
        config = json.loads((resources / CONFIG_FILE).read_text())
        self.arm = ArmModel.from_params(read_arm_file(resources / ARM_FILE).arm)
        self.input_kind = config["inputs"]
        self.output_list = list(config["outputs"])
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=COMMUNICATION_STEP)
        self.parameters: dict[str, Any] = {}
        for table, kind in ((BOOLEAN_PARAMETERS, Boolean), (INTEGER_PARAMETERS, Integer), (REAL_PARAMETERS, Real)):
            for name, (default, text) in table.items():
                self.parameters[name] = default
                self._register(kind, name, Fmi2Causality.parameter, Fmi2Variability.fixed, text, store=self.parameters)
        self.inputs = dict.fromkeys(input_names(self.arm, self.input_kind), 0.0)
        sensor_units = units(self.arm)
        for name in self.inputs:
            self._register(Real, name, Fmi2Causality.input, Fmi2Variability.continuous, describe(name, {}), store=self.inputs)
        self.values = dict.fromkeys(self.output_list, 0.0)
        for name in self.output_list:
            text = describe(name, sensor_units)
            self._register(Real, name, Fmi2Causality.output, Fmi2Variability.continuous, text, store=self.values, setter=False)
        self.start_time = 0.0
        self.cosim: ArmCosimulation | None = None

    def _register(self, kind, name: str, causality, variability, text: str, *, store: dict, setter: bool = True) -> None:
        def get():
            return store[name]

        def put(value):
            store[name] = value

        self.register_variable(
            kind(name, causality=causality, variability=variability, description=text or None, getter=get,
                 setter=put if setter else None),
            nested=False,
        )  # fmt: skip

    def to_xml(self, model_options: dict | None = None):
        """pythonfmu's model description, with the ``InitialUnknowns`` that FMI 2.0 asks for (every output,
        computed at initialization), which pythonfmu leaves out and FMPy's validation requires."""
        root = super().to_xml(model_options or {})
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs") if structure is not None else None
        if outputs is not None:
            from xml.etree.ElementTree import SubElement

            initial = SubElement(structure, "InitialUnknowns")
            for unknown in outputs:
                SubElement(initial, "Unknown", attrib={"index": unknown.get("index")})
        return root

    def setup_experiment(self, start_time: float, stop_time, tolerance) -> None:
        self.start_time = float(start_time)

    def exit_initialization_mode(self) -> None:
        try:
            self.cosim = self.build()
            self.cosim.start(self.start_time, list(self.inputs.values()))
            self._update()
        except (ValueError, SimulationDiverged) as e:
            self.log(str(e), Fmi2Status.error)
            raise

    def build(self) -> ArmCosimulation:
        """The co-simulation of the parameters as set; a ValueError (a ConfigError) names a bad one."""
        p = self.parameters
        disturbances: dict[str, Any] = {"friction": bool(p["friction"]), "cogging": bool(p["cogging"])}
        if disturbances["friction"]:
            friction = ("friction_stiffness", "static_torque", "coulomb_torque", "stribeck_velocity")
            disturbances.update({k: float(p[k]) for k in friction})
        if disturbances["cogging"]:
            k = len(COGGING["coefficients"])
            disturbances.update(
                cogging_amplitude=float(p["cogging_amplitude"]),
                cogging_poles=int(p["cogging_poles"]),
                cogging_coefficients=[float(p[f"cogging_coefficients_{j}"]) for j in range(1, k + 1)],
            )
        options = {"tol": float(p["tol"]), "dt": float(p["dt"]), "order": int(p["order"]) or None}
        return ArmCosimulation(
            self.arm,
            inputs=self.input_kind,
            disturbances=disturbances_from_dict(disturbances, where="parameter"),
            stepping=stepping_from_options(options, where="parameter"),
            restart_at_jumps=bool(p["restart_at_jumps"]),
        )

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.cosim is None:
            self.log("doStep before the FMU was initialized", Fmi2Status.error)
            return False
        try:
            self.cosim.step(current_time, step_size, np.fromiter(self.inputs.values(), dtype=float))
        except (ValueError, SimulationDiverged) as e:  # stalled too
            self.log(str(e), Fmi2Status.error)
            return False
        self._update()
        return True

    def _update(self) -> None:
        assert self.cosim is not None
        out = self.cosim.outputs()
        self.values.update({name: out[name] for name in self.output_list})
