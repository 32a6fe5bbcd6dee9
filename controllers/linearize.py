"""The engine's own continuous-time linearisation: centred differences of ``mj_forward``.

x = [q, v] of the chosen joints (all hinge or slide, so the tangent space is the joint space),
dx/dt = [v, qacc(q, v, u)]. The rotors' spin angles and rates are left out by default: they are
neutral (cyclic) states that no input controls; their speed enters as the operating point's parameter.

Coulomb friction (``frictionloss``) is switched off while differentiating: it is a constraint that holds
the joints still at zero velocity, so its centred difference is not a derivative. It acts on the
linear model as a disturbance, as in the paper's M_r terms. ``mjd_transitionFD`` is not used here: it
refuses RK4, and a first-order conversion of its discrete matrices is not accurate at h*omega ~ 0.2.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import control
import mujoco
import numpy as np

from gyromj.model import SPIN_JOINTS, Scene


@dataclass
class Linearization:
    """dx/dt = A x + B u around an operating point, with names.

    A: (n, n) [1/s, 1/s^2 ...]; B: (n, m) [per N m or N]; x = [q of joints, v of joints] in rad, m,
    rad/s, m/s; u = actuator controls (torques for motors) in N m.
    """

    A: np.ndarray
    B: np.ndarray
    state_names: list[str]
    input_names: list[str]
    joints: list[str]
    actuators: list[str]
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    meta: dict = field(default_factory=dict)

    def statespace(self) -> control.StateSpace:
        """The model as a python-control StateSpace (outputs: the full state)."""
        n = self.A.shape[0]
        return control.ss(
            self.A,
            self.B,
            np.eye(n),
            np.zeros((n, self.B.shape[1])),
            states=self.state_names,
            inputs=self.input_names,
            outputs=self.state_names,
        )


def default_joints(model: mujoco.MjModel) -> list[str]:
    """Every joint but the rotors' spin joints."""
    return [model.joint(i).name for i in range(model.njnt) if model.joint(i).name not in SPIN_JOINTS]


def linearize(
    scene: Scene,
    data: mujoco.MjData | None = None,
    joints: Sequence[str] | None = None,
    actuators: Sequence[str] | None = None,
    eps: float = 1e-4,
    eps_velocity: float = 1e-2,
    eps_control: float = 1e-2,
) -> Linearization:
    """Linearise the scene's continuous dynamics at data's state (default: the operating point).

    joints: the joints whose position and velocity form the state (default: all but the spin joints);
    actuators: the inputs (default: all actuators but the spin motors); eps, eps_velocity, eps_control:
    the centred steps in position [rad, m], velocity [rad/s, m/s] and control [N m] (within the motors'
    ranges). They are larger than the usual 1e-6 because MuJoCo's spin terms, of order n_g^2 J, round
    off at 1e-16 of their size and that rounding, divided by the step, lands in every entry: at 1e-6 it
    reached 2e-4 of the gyroscopic coupling (measured). qacc is at most quadratic in the velocities and
    linear in the controls, so a centred difference of them is exact at any step; in the positions the
    truncation error of a 1e-4 step is of order 1e-8 relative.
    """
    m = scene.model
    base = data if data is not None else scene.make_data()
    joints = list(joints) if joints is not None else default_joints(m)
    names = [m.actuator(i).name for i in range(m.nu)]
    actuators = list(actuators) if actuators is not None else [a for a in names if a not in SPIN_JOINTS]
    one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    for j in joints:
        if int(m.jnt_type[m.joint(j).id]) not in one_dof:
            raise ValueError(f"linearize: joint {j!r} is not a hinge or slide joint")
    dofs = np.array([m.joint(j).dofadr[0] for j in joints])
    qadr = np.array([m.joint(j).qposadr[0] for j in joints])
    act = np.array([m.actuator(a).id for a in actuators])

    saved_flags = m.opt.disableflags
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    d = mujoco.MjData(m)
    try:
        d.qpos[:], d.qvel[:], d.ctrl[:] = base.qpos, base.qvel, base.ctrl
        d.mocap_pos[:], d.mocap_quat[:] = base.mocap_pos, base.mocap_quat
        d.time = base.time
        q0, v0, u0 = d.qpos.copy(), d.qvel.copy(), d.ctrl.copy()

        def qacc() -> np.ndarray:
            mujoco.mj_forward(m, d)
            return d.qacc[dofs].copy()

        n, k = len(joints), len(actuators)
        dq = np.zeros((n, n))
        dv = np.zeros((n, n))
        du = np.zeros((n, k))
        for i in range(n):
            for sign in (1.0, -1.0):
                d.qpos[:] = q0
                d.qpos[qadr[i]] += sign * eps
                dq[:, i] += sign * qacc() / (2 * eps)
            d.qpos[:] = q0
            for sign in (1.0, -1.0):
                d.qvel[:] = v0
                d.qvel[dofs[i]] += sign * eps_velocity
                dv[:, i] += sign * qacc() / (2 * eps_velocity)
            d.qvel[:] = v0
        for i in range(k):
            for sign in (1.0, -1.0):
                d.ctrl[:] = u0
                d.ctrl[act[i]] += sign * eps_control
                du[:, i] += sign * qacc() / (2 * eps_control)
            d.ctrl[:] = u0
    finally:
        m.opt.disableflags = saved_flags

    a = np.block([[np.zeros((n, n)), np.eye(n)], [dq, dv]])
    b = np.vstack([np.zeros((n, k)), du])
    return Linearization(
        A=a,
        B=b,
        state_names=[f"{j}" for j in joints] + [f"{j}_rate" for j in joints],
        input_names=list(actuators),
        joints=list(joints),
        actuators=list(actuators),
        qpos=q0,
        qvel=v0,
        ctrl=u0,
        meta={"scenario": scene.scenario.name, "eps": eps, "eps_velocity": eps_velocity, "eps_control": eps_control},
    )
