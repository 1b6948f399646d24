"""flexarm_pin: highly flexible planar multi-link arms as Hencky bar chains on Pinocchio.

The stable Python API is the names of ``__all__`` (docs/api.md), importable from the
package itself::

    import flexarm_pin as fa
    arm = fa.ArmModel.from_params(fa.paper_arm(segments=20))
    path = fa.linear_path.for_arm(arm)
    ctrl = fa.RigidFeedforward(arm, path) + fa.JointPD.tracking(arm, path, kp=(25, 22), kd=(4.2, 2.2))
    run = fa.simulate(arm, ctrl, duration=path.duration, disturbances=fa.Disturbances.paper(), desired=path)

Each name is imported from its module on first use, so that ``import flexarm_pin``
stays cheap (the command line starts from it).
"""

from __future__ import annotations

import importlib

from flexarm_pin.core.version import __version__ as __version__  # re-exported: flexarm_pin.__version__

_EXPORTS = {  # name -> module, in the order of the data flow
    # parameters
    "ArmParams": "model.params",
    "LinkParams": "model.params",
    "PayloadParams": "model.params",
    "EndBodyParams": "model.params",
    "paper_arm": "model.params",
    # URDF and the model
    "arm_to_urdf": "model.urdf",
    "arm_to_mjcf": "model.mjcf",
    "ArmModel": "model.arm",
    # joint torques and disturbances
    "Disturbances": "model.torques",
    "FrictionParams": "model.torques",
    "CoggingParams": "model.torques",
    # desired paths
    "TipPath": "control.trajectories",
    "linear_path": "control.trajectories",
    "parabolic_path": "control.trajectories",
    # controllers
    "TorqueTable": "control.controllers",
    "JointReference": "control.controllers",
    "JointPD": "control.controllers",
    "ControllerSum": "simulation.feedback",
    "FiniteDifferenceGains": "simulation.feedback",
    "RigidFeedforward": "control.rigid",
    # integration
    "Fixed": "simulation.stepping",
    "Adaptive": "simulation.stepping",
    "simulate": "simulation.integrate",
    "simulate_reference": "simulation.reference",
    "sample_times": "simulation.integrate",
    "SimulationDiverged": "errors",
    "SimulationStalled": "errors",
    "SimulationInterrupted": "errors",
    # results, and scenarios run as the command does
    "RunResult": "simulation.results",
    "run_scenario": "config.scenario",
    # configuration files
    "load_arm": "config.files",
    "load_scenario": "config.files",
    # modes and statics
    "natural_modes": "model.modes",
    "NaturalModes": "model.modes",
    "damping_ratios": "model.modes",
    "static_equilibrium": "model.statics",
    # linear models and designs on them
    "linearize": "design.linear",
    "LinearModel": "design.linear",
    "motor_configuration": "design.linear",
    "modal_truncation": "design.reduce",
    "balanced_truncation": "design.reduce",
    "Shaper": "design.shapers",
    "make_shaper": "design.shapers",
    "design_lqg": "design.lqg",
    "LQGController": "design.lqg",
    # the paper's pipeline and sweeps
    "run_case": "studies.paper",
    "ShapingProblem": "preshape.optimize",
    "optimize_shaping": "preshape.optimize",
    "load_study": "studies.sweep",
    "run_study": "studies.sweep",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'flexarm_pin' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
