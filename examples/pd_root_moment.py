"""A controller of your own for ``flexarm simulate``: collocated PD plus root-moment feedback.

    flexarm simulate scenario.toml --controller examples/pd_root_moment.py:make -o run.npz

``make(arm, scenario)`` gets the ``ArmModel`` and the loaded scenario and returns
``u = controller(t, q, v)``, the N motor torques (N m) from the time (s) and all joint
angles and rates (rad, rad/s, URDF order); ``flexarm simulate`` adds it to the
scenario's own inputs (torque table, ``[control]``).

This one sums the package's PD on the rigid joint path of the scenario's ``[trajectory]``
(eqs. 20-22; the paper's plain-PD gains, eq. 19 without feedforward) and a feedback of
each link's root bending moment, as a strain gauge at the link root measures it
(``flexarm_pin.model.sensors.root_moment``: the spring moments kappa sin(phi) of eq. 9 at the root,
the package's one definition, the same as the ``root_moment`` of every run file).
The moment feedback acts on pseudo-joints, which the integrator treats explicitly: keep
its gain moderate (0.3 lowers the paper arm's largest tip error under plain PD slightly;
far larger gains make the steps collapse, and the run stops with a diagnosis).
"""

import numpy as np

from flexarm_pin.config.scenario import desired_path, scenario_controller
from flexarm_pin.model.sensors import root_moment

KP = [25.0, 22.0]  # N m/rad, the paper's
KD = [4.2, 2.2]  # N m s/rad, the paper's plain-PD baseline
K_MOMENT = 0.3  # N m of motor torque per N m of root moment


def make(arm, scenario):
    if scenario.trajectory is None:
        raise ValueError("this controller follows the scenario's [trajectory]; the scenario has none")
    sim = scenario.simulation
    pd = scenario_controller(  # the package's PD on the rigid joint path, gains declared to the integrator
        arm, path=desired_path(scenario.trajectory, arm), control={"kp": KP, "kd": KD},
        duration=sim.duration, output_dt=sim.output_dt,
    )  # fmt: skip

    def moment_feedback(t, q, v):
        return K_MOMENT * np.nan_to_num(root_moment(arm, q)[0])  # N m; a rigid link (no gauge) feeds back nothing

    return pd + moment_feedback  # controllers add
