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

__version__ = "0.1.0"

_EXPORTS = {  # name -> module, in the order of the data flow
    # parameters
    "ArmParams": "params",
    "LinkParams": "params",
    "PayloadParams": "params",
    "EndBodyParams": "params",
    "paper_arm": "params",
    # URDF and the model
    "arm_to_urdf": "urdf",
    "arm_to_mjcf": "mjcf",
    "ArmModel": "model",
    # joint torques and disturbances
    "Disturbances": "torques",
    "FrictionParams": "torques",
    "CoggingParams": "torques",
    # desired paths
    "TipPath": "trajectories",
    "linear_path": "trajectories",
    "parabolic_path": "trajectories",
    # controllers
    "TorqueTable": "control",
    "JointReference": "control",
    "JointPD": "control",
    "ControllerSum": "control",
    "FiniteDifferenceGains": "control",
    "RigidFeedforward": "rigid",
    # integration
    "Fixed": "stepping",
    "Adaptive": "stepping",
    "simulate": "integrate",
    "simulate_reference": "reference",
    "sample_times": "integrate",
    "SimulationDiverged": "integrate",
    "SimulationStalled": "integrate",
    # results, and scenarios run as the command does
    "RunResult": "results",
    "run_scenario": "scenario",
    # configuration files
    "load_arm": "config",
    "load_scenario": "config",
    # modes and statics
    "natural_modes": "modes",
    "NaturalModes": "modes",
    "damping_ratios": "modes",
    "static_equilibrium": "statics",
    # linear models and designs on them
    "linearize": "linearize",
    "LinearModel": "linearize",
    "motor_configuration": "linearize",
    "modal_truncation": "reduce",
    "balanced_truncation": "reduce",
    "Shaper": "shapers",
    "make_shaper": "shapers",
    "design_lqg": "lqg",
    "LQGController": "lqg",
    # the paper's pipeline and sweeps
    "run_case": "paper",
    "ShapingProblem": "optimize",
    "optimize_shaping": "optimize",
    "load_study": "sweep",
    "run_study": "sweep",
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
