"""``gyromj compare``: the nonlinear scene against its linear models.

For each amplitude a the scenario's platform starts a rad off on each of its three axes on a fixed base,
or (pedestal-excitation) the pedestal's prescribed motion is scaled by a; three models then run the same
initial condition, the same base motion (as the linear models' disturbance input: base angle, rate and
acceleration) and the same controller (the scenario's programmed control, as applied in the nonlinear
run, plus the LQR gains K designed on the engine's linearisation):

1. ``nonlinear``: the full MuJoCo scene (RK4), the controller called once per control period;
2. ``engine``: the engine's linearisation at the level operating point (gyromj.controllers.linearize),
   discretised with a zero-order hold at the control period by python-control, u = -K x;
3. ``paper``: the paper's analytic model (gyromj.paper_model) in the paper's own loop: its gains are
   designed on its own model (the same weights and design), and it runs at the physics step, since its
   massless gimbal frames put its nutation near J_go n_g / J_gk (about 750 Hz), beyond what the 1 kHz
   control period resolves.

Each also runs open loop (all motors off). The linear models know no Coulomb friction and no sensor
noise, so the comparison switches both off in the nonlinear run too (it compares dynamics, not
disturbances); the programmed control of holding level is zero torque at the level operating point.

Figures per amplitude, model and state: rms and peak of (linear - nonlinear), relative to the nonlinear
signal's rms; the first time the difference exceeds 10 % of that rms; and in total over the seven angles
(sqrt(sum rms(diff)^2 / sum rms(x)^2)).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from gyromj.errors import ConfigError
from gyromj.scenario import Scenario

MODELS = ("engine", "paper")
LOOPS = ("closed_loop", "open_loop")
VALIDITY = 0.10  # the linear model is trusted while its total rms difference stays within 10 %


def comparison_scenario(s: Scenario, amplitude: float, closed: bool) -> Scenario:
    """The case of one amplitude: a fixed base with the platform released amplitude off on each axis, or
    the pedestal excitation scaled by amplitude (platform level)."""
    excited = s.excitation.kind == "pedestal"
    if not (s.fixed_base or excited):
        raise ConfigError(
            f"scenario {s.name!r} moves the whole launcher; compare takes fixed-base scenarios "
            "(release, conical-scan, rest: the amplitude is the platform's initial displacement) or the pedestal "
            "excitation (pedestal-excitation: the amplitude scales the excitation)"
        )
    angles = [0.0] * 3 if excited else [amplitude] * 3
    pl = s.platform.model_copy(update={"initial_angles": angles, "bearing_friction": 0.0})
    gyros = {g: getattr(s, g).model_copy(update={"gimbal_friction": 0.0}) for g in ("gyro1", "gyro2")}
    control = s.control.model_copy(
        update={
            "angle_noise": 0.0,
            "rate_noise": 0.0,
            "angle_bias": 0.0,
            "rate_bias": 0.0,
            "mode": s.control.mode if closed else "none",
            "reference": "hold",
            "friction_feedforward": False,  # no friction here
        }
    )
    excitation = s.excitation.model_copy(update={"scale": amplitude if excited else 1.0})
    sim = s.sim.model_copy(update={"progress": False})
    return s.model_copy(update={"platform": pl, "control": control, "sim": sim, "excitation": excitation, **gyros})


def nonlinear_run(s: Scenario, base: list[str]) -> dict[str, np.ndarray]:
    """Once per control period: time, the subsystem's state (angles of SUBSYSTEM_JOINTS, then rates), the
    base joints' angles, rates and accelerations, and the programmed control the controller applied."""
    from gyromj.controllers.linearize import SUBSYSTEM_JOINTS
    from gyromj.controllers.record import ControlRecord
    from gyromj.model import build
    from gyromj.study import run

    scene = build(s)
    m = scene.model
    qadr = np.array([m.joint(j).qposadr[0] for j in SUBSYSTEM_JOINTS])
    dofs = np.array([m.joint(j).dofadr[0] for j in SUBSYSTEM_JOINTS])
    bq = np.array([m.joint(j).qposadr[0] for j in base], dtype=int)
    bv = np.array([m.joint(j).dofadr[0] for j in base], dtype=int)
    rows: list[np.ndarray] = []

    class Observer:  # a run component: each period's state and the feedforward the controller emitted
        control = ControlRecord()

        def read_control(self, record: ControlRecord) -> None:
            self.control = record

        def before_step(self, d) -> None:
            w = np.concatenate([d.qpos[bq], d.qvel[bv], d.qacc[bv]])
            rows.append(np.concatenate([[d.time], d.qpos[qadr], d.qvel[dofs], w, self.control.feedforward]))

    run(s, scene=scene, observers=[Observer()])
    block = np.array(rows)
    n, nb = 2 * len(SUBSYSTEM_JOINTS), len(base)
    return {
        "t": block[:, 0],
        "x": block[:, 1 : 1 + n],
        "w": block[:, 1 + n : 1 + n + 3 * nb],
        "u_p": block[:, 1 + n + 3 * nb :],
    }


def base_selection(joints: list[str], base: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """S (joints x base): the platform joint turning about each base joint's axis (pitch, tilt); and the
    map from the disturbance w = [angles, rates, accelerations] to the measured-state offset (inertial
    platform angle = joint + base angle, rate likewise)."""
    axis_of = {"pitch": "platform_pitch", "tilt": "platform_roll"}
    n, nb = len(joints), len(base)
    select = np.zeros((n, nb))
    for col, joint in enumerate(base):
        platform = axis_of.get(joint.rsplit("_", 1)[-1])
        if platform is not None:
            select[joints.index(platform), col] = 1.0
    offset = np.zeros((2 * n, 3 * nb))
    offset[:n, :nb] = select
    offset[n:, nb : 2 * nb] = select
    return select, offset


def paper_disturbance(paper, select: np.ndarray) -> np.ndarray:
    """E of the paper's model: M (q'' + S alpha_b) + G (q' + S omega_b) = u, so the rate rows get
    -M^-1 G S omega_b - S alpha_b (its p*, q*, r* terms; no gravity, so no base-angle column)."""
    n, nb = select.shape
    e = np.zeros((2 * n, 3 * nb))
    e[n:, nb : 2 * nb] = -np.linalg.solve(paper.M, paper.G @ select)
    e[n:, 2 * nb :] = -select
    return e


def linear_run(a, b, e, k, offset, x0, dt, u_p, w) -> np.ndarray:
    """x_k of the model discretised at dt (ZOH of u and w, python-control) with u = u_p - K (x + offset w)
    (closed loop) or u = 0 (k None), from x0."""
    import control

    n, m_u = a.shape[0], b.shape[1]
    inputs = np.hstack([b, e]) if e.size else b
    sampled = control.c2d(control.ss(a, inputs, np.eye(n), np.zeros((n, inputs.shape[1]))), dt)
    bd, ed = sampled.B[:, :m_u], sampled.B[:, m_u:]
    if k is None:
        ad, bu, bw = sampled.A, np.zeros_like(bd), ed
    else:
        ad, bu, bw = sampled.A - bd @ k, bd, ed - bd @ k @ offset if e.size else ed
    drive = np.hstack([bu, bw]) if e.size else bu
    loop = control.ss(ad, drive, np.eye(n), np.zeros((n, drive.shape[1])), dt)
    steps = len(u_p)
    u = np.hstack([u_p, w]) if e.size else u_p
    with np.errstate(over="ignore", invalid="ignore"):  # an unstable loop overflows: reported as diverged
        response = control.forced_response(loop, T=np.arange(steps) * dt, U=u.T, X0=x0)
    return np.asarray(response.states).T


def differences(x_lin: np.ndarray, x_nl: np.ndarray, t: np.ndarray, names: list[str]) -> dict[str, Any]:
    if not np.isfinite(x_lin).all() or np.abs(x_lin).max() > 1e6:
        # the linear loop diverged (its model with these gains is unstable): no figures, say so
        gone = np.nonzero(~np.isfinite(x_lin).all(axis=1) | (np.abs(x_lin).max(axis=1) > 1e6))[0]
        return {"total_rms_error_rel": None, "diverged_at_s": float(t[gone[0]]), "per_state": {}}
    diff = x_lin - x_nl
    rms_x = np.sqrt(np.mean(x_nl**2, axis=0))
    rms_d = np.sqrt(np.mean(diff**2, axis=0))
    peak_d = np.abs(diff).max(axis=0)
    per_state = {}
    for i, name in enumerate(names):
        over = np.nonzero(np.abs(diff[:, i]) > VALIDITY * rms_x[i])[0]
        per_state[name] = {
            "rms_error_rel": float(rms_d[i] / rms_x[i]) if rms_x[i] > 0 else None,
            "peak_error_rel": float(peak_d[i] / rms_x[i]) if rms_x[i] > 0 else None,
            "rms_error": float(rms_d[i]),
            "first_exceeds_10pct_s": float(t[over[0]]) if len(over) else None,
        }
    angles = slice(0, len(names) // 2)
    total = math.sqrt(float((rms_d[angles] ** 2).sum() / max((rms_x[angles] ** 2).sum(), 1e-300)))
    return {"total_rms_error_rel": total, "per_state": per_state}


def run_compare(s: Scenario, amplitudes: list[float], out: Path, show: bool = True) -> dict[str, Any]:
    """The nonlinear scene against the engine's and the paper's linear models at each amplitude, open and
    closed loop; show: print the progress on standard error."""
    from gyromj.compare_matrices import compare as compare_matrices
    from gyromj.compare_matrices import paper_configuration
    from gyromj.controllers.feedback import PlatformController
    from gyromj.controllers.linearize import base_joints, controlled_subsystem
    from gyromj.model import build
    from gyromj.paper_model import paper_model
    from gyromj.plots import plot_compare
    from gyromj.progress import Progress

    out.mkdir(parents=True, exist_ok=True)
    level = build(comparison_scenario(s, 0.0, closed=True))
    engine = controlled_subsystem(level)
    controller = PlatformController(level) if s.control.mode in ("correction", "both") else None
    gains = controller.gains.K if controller is not None else None
    paper = paper_model(s)
    # The paper's loop as the paper closed it: gains designed on its own model (same weights, same
    # design), sampled at the physics step: its massless frames put its nutation near J_go n_g / J_gk
    # (750 Hz), which the 1 kHz control period would alias.
    fine, ratio = s.sim.timestep, s.steps_per_control
    paper_gains = None
    if controller is not None:
        from gyromj.controllers.feedback import load_weights
        from gyromj.controllers.lqr import design

        q, r, _ = load_weights(level)
        paper_gains = design(paper.A, paper.B, q, r, fine, s.control.design).K
    names = engine.state_names
    base = base_joints(level)
    select, offset = base_selection(engine.joints, base)
    e_engine, e_paper = engine.meta["E"], paper_disturbance(paper, select)
    dt = s.sim.ctrl_dt
    summary: dict[str, Any] = {"scenario": s.name, "amplitudes_rad": amplitudes, "state_names": names}
    rms: dict[str, dict[str, float]] = {f"{m}_{loop}": {} for m in MODELS for loop in LOOPS}
    details: dict[str, Any] = {}
    trajectories: dict[str, Any] = {}
    progress = Progress("compare", len(amplitudes) * len(LOOPS), "cases (amplitude, loop)", show=show)
    unit = "x the excitation" if s.excitation.kind == "pedestal" else "rad"  # (as cmd_compare names them)
    done = 0
    for amplitude in amplitudes:
        for loop in LOOPS:
            closed = loop == "closed_loop"
            case = comparison_scenario(s, amplitude, closed)
            nl = nonlinear_run(case, base)
            t, x_nl = nl["t"], nl["x"]
            u_fine, w_fine = np.repeat(nl["u_p"], ratio, axis=0), np.repeat(nl["w"], ratio, axis=0)
            runs = {
                "engine": linear_run(engine.A, engine.B, e_engine, gains if closed else None, offset, x_nl[0], dt,
                                     nl["u_p"], nl["w"]),
                "paper": linear_run(paper.A, paper.B, e_paper, paper_gains if closed else None, offset, x_nl[0],
                                    fine, u_fine, w_fine)[::ratio],
            }  # fmt: skip
            for model, x_lin in runs.items():
                figures = differences(x_lin, x_nl, t, names)
                rms[f"{model}_{loop}"][repr(amplitude)] = figures["total_rms_error_rel"]
                details[f"{model}_{loop}@{amplitude!r}"] = figures
            trajectories[(amplitude, loop)] = (t, {"nonlinear": x_nl, **runs})
            write_mcap(out / f"compare-{loop}-{amplitude:g}.mcap", t, {"nonlinear": x_nl, **runs}, names, case)
            done += 1
            progress(done, f"amplitude {amplitude:g} {unit}, {loop.replace('_', ' ')}")
    trusted = []
    for a in sorted(amplitudes):  # the largest amplitude up to which every one is within 10 %
        value = rms["engine_closed_loop"][repr(a)]
        if value is None or value > VALIDITY:
            break
        trusted.append(a)
    summary["rms_error_rel"] = rms
    summary["linear_validity_amplitude_rad"] = max(trusted) if trusted else None
    summary["details"] = details
    for key, real in (
        ("paper_model_ab_max_entry_rel_diff", False),
        ("paper_model_ab_max_entry_rel_diff_real_frames", True),
    ):
        summary[key] = compare_matrices(paper_configuration(str(s.name), [], real_frames=real))["max_entry_rel_diff"]
    summary["figures"] = [str(p) for p in plot_compare(trajectories, rms, names, out, VALIDITY)]
    return summary


def write_mcap(path: Path, t: np.ndarray, runs: dict[str, np.ndarray], names: list[str], s: Scenario) -> None:
    """One file, one topic per model (/nonlinear/state, /engine/state, /paper/state), JSON messages."""
    from mcap.writer import Writer

    from gyromj.mcaplog import EPOCH_NS, run_metadata

    schema = {"type": "object", "properties": {n: {"type": "number"} for n in names}}
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start(profile="", library="gyromj compare")
        sid = writer.register_schema(
            name="gyromj.SubsystemState", encoding="jsonschema", data=json.dumps(schema).encode()
        )
        channels = {
            m: writer.register_channel(topic=f"/{m}/state", message_encoding="json", schema_id=sid) for m in runs
        }
        for k, time_s in enumerate(t):
            stamp = EPOCH_NS + int(round(time_s * 1e9))
            for model, x in runs.items():
                data = json.dumps({n: float(v) for n, v in zip(names, x[k])}).encode()
                writer.add_message(channel_id=channels[model], log_time=stamp, publish_time=stamp, data=data)
        for name, record in run_metadata(s).items():  # the provenance every gyromj log carries
            writer.add_metadata(name, record)
        writer.add_metadata(
            "gyromj.compare", {"scenario": s.name, "initial_angles": json.dumps(s.platform.initial_angles)}
        )
        writer.finish()
