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
from contextlib import contextmanager
from dataclasses import dataclass, field

import control
import mujoco
import numpy as np

from gyromj.model import Scene, engine_warnings
from gyromj.names import CORRECTION_MOTORS, SPIN_JOINTS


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


@contextmanager
def frictionless_copy(model: mujoco.MjModel, state: mujoco.MjData):
    """A working MjData holding state's positions, velocities, controls and mocap poses, with Coulomb
    friction switched off in the model for as long as the block runs (see the module's docstring).
    MuJoCo's warnings meanwhile are not printed: a model its differences overflow is refused by the
    design that uses it, naming why (gyromj.controllers.lqr.design)."""
    saved = model.opt.disableflags
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:], d.ctrl[:] = state.qpos, state.qvel, state.ctrl
    d.mocap_pos[:], d.mocap_quat[:] = state.mocap_pos, state.mocap_quat
    d.time = state.time
    try:
        with engine_warnings(say=False):
            yield d
    finally:
        model.opt.disableflags = saved


def centred(evaluate, array: np.ndarray, indices: np.ndarray, step: float, rows: int) -> np.ndarray:
    """(rows, len(indices)): d(evaluate())/d(array[i]) for i in indices by centred differences, with
    evaluate() returning (rows,); array is left as it was."""
    columns = []
    for i in indices:
        origin = array[i]
        array[i] = origin + step
        plus = evaluate()
        array[i] = origin - step
        minus = evaluate()
        array[i] = origin
        columns.append((plus - minus) / (2 * step))
    return np.array(columns).T if columns else np.zeros((rows, 0))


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
    from gyromj import arguments
    from gyromj.errors import ConfigError

    m = scene.model
    arguments.optional("data", data, mujoco.MjData, " (scene.make_data())")
    for name, step in (("eps", eps), ("eps_velocity", eps_velocity), ("eps_control", eps_control)):
        arguments.positive(name, step, allow_none=False)
    base = data if data is not None else scene.make_data()
    joints = (
        list(arguments.strings("joints", joints, "['platform_pitch']")) if joints is not None else default_joints(m)
    )
    names = [m.actuator(i).name for i in range(m.nu)]
    actuators = (list(arguments.strings("actuators", actuators, "['platform_pitch']")) if actuators is not None
                 else [a for a in names if a not in SPIN_JOINTS])  # fmt: skip
    known = {m.joint(i).name for i in range(m.njnt)}
    for given, have, what in ((joints, known, "joints"), (actuators, set(names), "actuators")):
        unknown = [n for n in given if n not in have]
        if unknown:
            raise ConfigError(f"{what}: {unknown[0]!r} is not one of the scene's {what} ({', '.join(sorted(have))})")
    one_dof = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    for j in joints:
        if int(m.jnt_type[m.joint(j).id]) not in one_dof:
            raise ValueError(f"linearize: joint {j!r} is not a hinge or slide joint")
    dofs = np.array([m.joint(j).dofadr[0] for j in joints])
    qadr = np.array([m.joint(j).qposadr[0] for j in joints])
    act = np.array([m.actuator(a).id for a in actuators])

    n, k = len(joints), len(actuators)
    with frictionless_copy(m, base) as d:
        q0, v0, u0 = d.qpos.copy(), d.qvel.copy(), d.ctrl.copy()

        def qacc() -> np.ndarray:
            mujoco.mj_forward(m, d)
            return d.qacc[dofs].copy()

        dq = centred(qacc, d.qpos, qadr, eps, n)
        dv = centred(qacc, d.qvel, dofs, eps_velocity, n)
        du = centred(qacc, d.ctrl, act, eps_control, n)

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


# The controlled subsystem (paper eq. 5.4 plus the platform angles it omits): gyro gimbal angles and
# rates, platform angles and rates; inputs: all seven correction motors.
SUBSYSTEM_JOINTS = (
    "gyro1_inner", "gyro1_outer", "gyro2_outer", "gyro2_inner", "platform_roll", "platform_pitch", "platform_yaw"
)  # fmt: skip
# The paper's names of those joints, in that order.
PAPER_NAMES = ("psi_g1", "theta_g1", "psi_g2", "theta_g2", "phi_p", "theta_p", "psi_p")


def base_joints(scene: Scene) -> list[str]:
    """The joints of the body the gyro platform is mounted on: its motion is the disturbance."""
    mount = scene.scenario.platform.mount
    return [j for j in (f"{mount}_pitch", f"{mount}_tilt", f"{mount}_z") if scene.has_joint(j)]


def controlled_subsystem(
    scene: Scene,
    data: mujoco.MjData | None = None,
    eps: float = 1e-4,
    eps_velocity: float = 1e-2,
    eps_control: float = 1e-2,
) -> Linearization:
    """The gyro platform's linear model on a base whose motion is prescribed (the paper's model).

    dx/dt = A x + B u + E w with x = [angles of SUBSYSTEM_JOINTS, their rates] (14), u = the seven
    correction motors [N m], w = [base pitch, tilt, vertical position; their rates; their
    accelerations] of the mount body's joints (rad, m; rad/s, m/s; rad/s^2, m/s^2), in ``meta["E"]``
    (names in ``meta["disturbance_names"]``). With the base at rest the platform's joint angles are its
    inertial attitude; on a moving base its inertial attitude is joint angle plus base angle.

    Every DOF outside the subsystem follows its prescribed acceleration (zero for A and B; the rotors
    keep their speed), so qacc_s = M_ss^-1 (qfrc_smooth_s - M_so a_o): the subsystem rows of the
    equations of motion, with MuJoCo's forces (gyroscopic, Coriolis, gravity, damping, actuators).
    Steps as in :func:`linearize`.
    """
    m = scene.model
    d0 = data if data is not None else scene.make_data()
    s_dofs = np.array([m.joint(j).dofadr[0] for j in SUBSYSTEM_JOINTS])
    s_qadr = np.array([m.joint(j).qposadr[0] for j in SUBSYSTEM_JOINTS])
    base = base_joints(scene)
    b_dofs = np.array([m.joint(j).dofadr[0] for j in base], dtype=int)
    b_qadr = np.array([m.joint(j).qposadr[0] for j in base], dtype=int)
    act = np.array([m.actuator(a).id for a in CORRECTION_MOTORS])
    full = np.zeros((m.nv, m.nv))

    with frictionless_copy(m, d0) as d:
        q0, v0, u0 = d.qpos.copy(), d.qvel.copy(), d.ctrl.copy()

        def held_qacc() -> np.ndarray:
            mujoco.mj_forward(m, d)
            mujoco.mj_fullM(m, d, full)
            return np.linalg.solve(full[np.ix_(s_dofs, s_dofs)], d.qfrc_smooth[s_dofs])

        n_s = len(s_dofs)
        dq = centred(held_qacc, d.qpos, s_qadr, eps, n_s)
        dv = centred(held_qacc, d.qvel, s_dofs, eps_velocity, n_s)
        du = centred(held_qacc, d.ctrl, act, eps_control, n_s)
        e_q = centred(held_qacc, d.qpos, b_qadr, eps, n_s)
        e_v = centred(held_qacc, d.qvel, b_dofs, eps_velocity, n_s)
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, full)
        e_a = -np.linalg.solve(full[np.ix_(s_dofs, s_dofs)], full[np.ix_(s_dofs, b_dofs)])

    n, k = len(s_dofs), len(act)
    zeros = np.zeros((n, len(b_dofs)))
    joints = list(SUBSYSTEM_JOINTS)
    return Linearization(
        A=np.block([[np.zeros((n, n)), np.eye(n)], [dq, dv]]),
        B=np.vstack([np.zeros((n, k)), du]),
        state_names=joints + [f"{j}_rate" for j in joints],
        input_names=list(CORRECTION_MOTORS),
        joints=joints,
        actuators=list(CORRECTION_MOTORS),
        qpos=q0,
        qvel=v0,
        ctrl=u0,
        meta={
            "scenario": scene.scenario.name,
            "E": np.block([[zeros, zeros, zeros], [e_q, e_v, e_a]]),
            "disturbance_names": list(base) + [f"{j}_rate" for j in base] + [f"{j}_acc" for j in base],
            "paper_names": list(PAPER_NAMES),
            "eps": eps,
            "eps_velocity": eps_velocity,
        },
    )


def closed_loop_with_base(lin: Linearization, k: np.ndarray) -> dict[str, np.ndarray]:
    """The loop closed by u = -K x_measured, where the platform's measured attitude and rate are
    inertial (joint + base): dx/dt = A_cl x + G_angle theta_b + G_rate omega_b + G_acc alpha_b.

    Returns A_cl and the three G matrices (columns: the mount's base joints, as in the disturbance
    names), in the subsystem's joint-space state.
    """
    n = lin.A.shape[0] // 2
    names = lin.meta["disturbance_names"]
    nb = len(names) // 3
    base = names[:nb]
    e = lin.meta["E"]
    # base joint -> the platform joint about the same axis (vertical motion has none)
    axis_of = {"pitch": "platform_pitch", "tilt": "platform_roll"}
    s_angle = np.zeros((2 * n, nb))
    s_rate = np.zeros((2 * n, nb))
    for col, joint in enumerate(base):
        platform = axis_of.get(joint.rsplit("_", 1)[-1])
        if platform is not None:
            row = lin.joints.index(platform)
            s_angle[row, col] = 1.0
            s_rate[n + row, col] = 1.0
    bk = lin.B @ k
    return {
        "A_cl": lin.A - bk,
        "G_angle": e[:, :nb] - bk @ s_angle,
        "G_rate": e[:, nb : 2 * nb] - bk @ s_rate,
        "G_acc": e[:, 2 * nb :],
        "S_rate": s_rate,
        "base": np.array(base),
    }
