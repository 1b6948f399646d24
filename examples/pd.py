"""The smallest controller of your own: a collocated PD on the scenario's desired path.

    flexarm simulate scenario.toml --controller examples/pd.py:make -o run.npz

``make(arm, scenario)`` gets the ``ArmModel`` and the loaded scenario and returns
``u = controller(t, q, v)``: the N motor torques (N m) from the time (s) and all joint
angles and rates (rad, rad/s, in URDF joint order; ``arm.motor_v`` picks the motors).
``flexarm simulate`` adds it to the scenario's own inputs (torque table, [control]).
The controller declares no gains: the integrator estimates its motor feedback by finite
differences and treats it implicitly, as it does the package's ``JointPD``.
"""

import numpy as np

from flexarm_pin.config.scenario import desired_path
from flexarm_pin.control.controllers import JointPD

KP = np.array([25.0, 22.0])  # N m/rad, the paper's
KD = np.array([4.2, 2.2])  # N m s/rad, the paper's plain-PD baseline


def make(arm, scenario):
    if scenario.trajectory is None:
        raise ValueError("this controller follows the scenario's [trajectory]; the scenario has none")
    path = desired_path(scenario.trajectory, arm)
    # the rigid motor angles of the desired tip path (eq. 1), tabulated on the run's samples
    reference = JointPD.tracking(arm, path, kp=KP, kd=KD, sample_dt=scenario.simulation.output_dt).reference
    motors = arm.motor_v

    def controller(t, q, v):
        theta_d, dtheta_d = reference(t)
        return KP * (theta_d - q[motors]) + KD * (dtheta_d - v[motors])

    return controller
