"""``gyromj accuracy``: the physics timestep chosen by a study, not by habit.

For a ladder of timesteps (each a whole fraction of the 1 ms control period), the engine is held to
closed-form laws and to a reference run at a quarter of the smallest step:

* each gyroscope, held in a still platform (docs/sources.md §2): the steady precession rate against
  M / H, the nutation frequency against H / sqrt(I1 I2) (I1, I2 from the compiled mass matrix), the
  nutation amplitude's numerical change per second with friction off (RK4 loses about (w h)^6 / 144
  of it per step), the rotor's spin drift with no axial torque;
* the pedestal's heave alone against the closed-form period sqrt(sum k / m) / 2 pi, and the energy of
  the launcher's undamped free vibration;
* the headline figures of ``release``, ``conical-scan`` and ``battlefield`` (shortened runs) against the
  same runs at the reference step.

Every measure has a gate (:data:`GATES`, each with its reason); the recommended timestep is the largest
of the ladder that holds every gate. ``--out DIR`` writes ``accuracy.json`` and ``accuracy.png``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from gyromj.executor import LocalExecutor

# Each a whole fraction of the 1 ms control period: 10, 8, 6, 5 and 4 steps.
LADDER = (1.0e-4, 1.25e-4, 1.0e-3 / 6, 2.0e-4, 2.5e-4)


@dataclass(frozen=True)
class Gate:
    """A bound on one measure's error, its unit and why it is where it is."""

    limit: float
    unit: str
    reason: str


GATES = {
    "precession_rate": Gate(
        5e-3, "relative", "the steady precession's mean over 0.8 s holds M/H to 0.5 % (its nutation ripple)"
    ),
    "nutation_frequency": Gate(
        1e-4, "relative", "0.01 %: below any uncertainty of the rotor's inertias; RK4's phase error ~ (w h)^4 / 120"
    ),
    "nutation_amplitude": Gate(
        5e-3, "per second", "numerical decay or growth of the free nutation under 0.5 %/s (RK4: ~ (w h)^6 / 144 a step)"
    ),
    "spin_drift": Gate(1e-10, "relative", "the rotor's spin with no axial torque constant to 1e-10 over 1 s"),
    "heave_frequency": Gate(1e-6, "relative", "the mount's heave frequency against its closed form"),
    "energy": Gate(1e-6, "relative", "the undamped launcher vibration's energy, kept to 1e-6 of it over 2 s"),
    "headline": Gate(
        1e-3, "relative", "every headline figure within 0.1 % of the reference run (they are reported to 3-4 digits)"
    ),
    "headline_db": Gate(0.01, "dB", "the isolation ratios within 0.01 dB of the reference run"),
}

# The figures compared with the reference run, per study run: (scenario, duration [s], summary keys).
HEADLINE_RUNS = {
    "release": ("release", 2.0, ("platform_peak_error_rad", "platform_rms_error_rad", "platform_itae_rad_s2")),
    "conical-scan": ("conical-scan", 2.0, ("tracking_error_rel", "platform_rms_error_rad", "platform_itae_rad_s2")),
    "battlefield": (
        "battlefield",
        5.0,
        ("platform_rms_error_rad", "platform_peak_error_rad", "pedestal_rms_angle_rad", "isolation_db"),
    ),
}
FRICTIONLESS = (
    "platform.bearing_friction=0",
    "platform.bearing_damping=0",
    "gyro1.gimbal_friction=0",
    "gyro1.gimbal_damping=0",
    "gyro2.gimbal_friction=0",
    "gyro2.gimbal_damping=0",
)
SPIN_MOTOR_GROUP = 3  # the spin motors' actuator group (gyromj/mjcf/gyro_platform.xml)


def _scenario(h: float, *overrides: str, name: str = "rest"):
    from gyromj.scenario import load

    return load(name, [*overrides, f"sim.timestep={h!r}", "sim.progress=false"])


def _only(s, keep: Sequence[str], equilibrium: bool = False):
    """The scene with every joint but ``keep`` locked (welded to its parent)."""
    from gyromj.model import build, build_spec

    return build(s, lock=[j.name for j in build_spec(s).joints if j.name not in keep], equilibrium=equilibrium)


def zero_crossing_frequency(t: np.ndarray, x: np.ndarray) -> float:
    """Frequency [Hz] from the linearly interpolated zero crossings of x(t), a signal centred on zero."""
    idx = np.nonzero(np.signbit(x[:-1]) != np.signbit(x[1:]))[0]
    crossings = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    return 1.0 / (2.0 * np.mean(np.diff(crossings)))


def _trace(m, d, dof: int, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    n = int(round(seconds / m.opt.timestep))
    t, x = np.empty(n), np.empty(n)
    for k in range(n):
        mujoco.mj_step(m, d)
        t[k], x[k] = d.time, d.qvel[dof]
    return t, x


GYRO_AXES = {
    # gyro: (spin axis, inner gimbal axis, outer gimbal axis), in the platform frame
    1: (np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])),
    2: (np.array([0, 1.0, 0]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0])),
}


def precession(h: float, i: int, torque: float = 0.01) -> tuple[float, float]:
    """Gyro i in a still platform, Coulomb friction off (it would hold the gimbal), a constant torque
    [N m] on its inner gimbal: the outer gimbal's mean rate over 0.8 s after 0.2 s, and the closed form
    (Omega x H = M, Omega normal to H) [rad/s]."""
    s = _scenario(h, f"gyro{i}.gimbal_friction=0")
    gyro = s.gyro1 if i == 1 else s.gyro2
    scene = _only(s, [f"gyro{i}_outer", f"gyro{i}_inner", f"gyro{i}_spin"])
    m, d = scene.model, scene.make_data()  # the rotor at n_g, its spin motor commanding n_g
    d.actuator(f"gyro{i}_inner").ctrl = torque
    spin_axis, inner_axis, outer_axis = GYRO_AXES[i]
    momentum = gyro.rotor_polar_inertia * gyro.spin_rate
    expected = float(np.cross(momentum * spin_axis, torque * inner_axis) @ outer_axis) / momentum**2
    outer = int(m.joint(f"gyro{i}_outer").dofadr[0])
    _trace(m, d, outer, 0.2)  # the nutation transient rings down a little
    _, rate = _trace(m, d, outer, 0.8)
    return float(rate.mean()), expected


def free_nutation(h: float, i: int, seconds: float = 1.0) -> dict[str, float]:
    """Gyro i in a still platform, friction and axial torque off, after a 0.01 rad/s kick on its inner
    gimbal, for ``seconds``: the nutation's frequency (zero crossings) and its closed form H / sqrt(I1 I2)
    (I1, I2 from the compiled mass matrix) [Hz]; the amplitude's logarithmic change per second [1/s], from
    the gimbals' kinetic energy (which the workless gyroscopic coupling keeps: its mean over the first and the last
    period, free of the sampling of peaks); and the rotor's relative spin change."""
    s = _scenario(h, *FRICTIONLESS)
    gyro = s.gyro1 if i == 1 else s.gyro2
    scene = _only(s, [f"gyro{i}_outer", f"gyro{i}_inner", f"gyro{i}_spin"])
    m = scene.model
    m.opt.disableactuator = 1 << SPIN_MOTOR_GROUP
    d = scene.make_data()
    inner, outer, spin = (int(m.joint(f"gyro{i}_{j}").dofadr[0]) for j in ("inner", "outer", "spin"))
    spin0 = float(d.qvel[spin])
    d.qvel[inner] = 0.01  # rad/s
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    predicted_hz = gyro.rotor_polar_inertia * gyro.spin_rate / math.sqrt(full[outer, outer] * full[inner, inner])
    predicted_hz /= 2 * math.pi
    gimbals = [inner, outer]
    block = full[np.ix_(gimbals, gimbals)]
    n = int(round(seconds / h))
    t, rate, energy = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        mujoco.mj_step(m, d)
        v = d.qvel[gimbals]
        t[k], rate[k], energy[k] = d.time, v[0], 0.5 * v @ block @ v
    period = int(round(1.0 / predicted_hz / h))
    first, last = math.sqrt(energy[:period].mean()), math.sqrt(energy[-period:].mean())
    return {
        "frequency_hz": zero_crossing_frequency(t, rate),
        "closed_form_hz": predicted_hz,
        # logarithmic: exact for the geometric decay of a constant factor per step
        "amplitude_change_per_s": math.log(last / first) / (t[-period // 2] - t[period // 2]),
        "spin_change": float(d.qvel[spin]) / spin0 - 1.0,
    }


def gyro_laws(h: float, i: int) -> dict[str, float]:
    """Gyro i's errors against its closed-form laws at timestep h (relative; the amplitude's per second)."""
    rate, expected = precession(h, i)
    nutation = free_nutation(h, i)
    return {
        "precession_rate": abs(rate / expected - 1.0),
        "nutation_frequency": abs(nutation["frequency_hz"] / nutation["closed_form_hz"] - 1.0),
        "nutation_amplitude": abs(nutation["amplitude_change_per_s"]),
        "spin_drift": abs(nutation["spin_change"]),
        "nutation_hz": nutation["closed_form_hz"],
    }


def heave_frequency(h: float) -> float:
    """The pedestal's heave alone, gravity off: relative error of its zero-crossing frequency."""
    s = _scenario(h, "pedestal.mount_damping=[0, 0, 0, 0]")
    scene = _only(s, ["pedestal_z"])
    m = scene.model
    m.opt.gravity[:] = 0
    d = mujoco.MjData(m)
    d.joint("pedestal_z").qpos = 1e-3
    n = int(round(2.0 / h))
    t, z = np.empty(n), np.empty(n)
    for k in range(n):
        mujoco.mj_step(m, d)
        t[k], z[k] = d.time, d.joint("pedestal_z").qpos[0]
    carried = float(m.body_subtreemass[m.body("pedestal").id])
    expected = math.sqrt(sum(s.pedestal.mount_stiffness) / carried) / (2 * math.pi)
    return abs(zero_crossing_frequency(t, z) / expected - 1.0)


def energy_drift(h: float) -> float:
    """The launcher's undamped free vibration (rotors still, missiles held): the largest change of its
    total energy over 2 s, relative to the vibration's energy."""
    from gyromj.model import build
    from gyromj.names import MISSILES

    s = _scenario(
        h,
        *FRICTIONLESS,
        "vehicle.suspension_damping=0",
        "pedestal.mount_damping=[0, 0, 0, 0]",
        "turret.mount_damping=[0, 0, 0, 0]",
        "gyro1.spin_rate=1e-12",
        "gyro2.spin_rate=1e-12",
    )
    scene = build(s, lock=[f"{name}_rail" for name in MISSILES])
    m = scene.model
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = scene.make_data()
    d.qvel[:] = 0
    mujoco.mj_forward(m, d)
    rest = d.energy.sum()
    for joint in ("pedestal_z", "pedestal_pitch", "pedestal_tilt", "turret_z", "turret_pitch", "turret_tilt"):
        d.qpos[m.joint(joint).qposadr[0]] += 1e-3
    mujoco.mj_forward(m, d)
    e0 = d.energy.sum()
    per_ms = int(round(1e-3 / h))
    worst = 0.0
    for _ in range(2000):  # 2 s, every 1 ms
        mujoco.mj_step(m, d, nstep=per_ms)
        worst = max(worst, abs(d.energy.sum() - e0))
    return worst / (e0 - rest)


def headline(h: float, key: str) -> tuple[dict[str, float], float]:
    """The headline figures of one study run at timestep h, and its wall time per simulated second."""
    from gyromj.study import run

    scenario, duration, keys = HEADLINE_RUNS[key]
    s = _scenario(h, name=scenario)
    result = run(s, duration=duration)
    summary = result.summary.to_dict()
    figures: dict[str, float] = {}
    for k in keys:
        value = summary[k]
        if isinstance(value, dict):
            figures.update({f"{k}[{f} Hz]": v for f, v in value.items() if v is not None})
        elif value is not None:
            figures[k] = value
    return figures, result.summary.wall_time_s / result.summary.sim_time_s


def _job(job: tuple[str, float, object]):
    kind, h, arg = job
    if kind == "gyro":
        return gyro_laws(h, arg)
    if kind == "heave":
        return heave_frequency(h)
    if kind == "energy":
        return energy_drift(h)
    return headline(h, arg)


def study(ladder: Sequence[float], workers: int = 2, show: bool = True) -> dict:
    """Every measure at each timestep of the ladder and at the reference (a quarter of the smallest);
    show: print the progress (runs done, time left) on standard error."""
    from gyromj.progress import Progress

    ladder = sorted(ladder)
    reference = ladder[0] / 4
    jobs = []
    for h in ladder:
        jobs += [("gyro", h, 1), ("gyro", h, 2), ("heave", h, None), ("energy", h, None)]
    for h in (*ladder, reference):
        jobs += [("headline", h, key) for key in HEADLINE_RUNS]
    from gyromj.study import load_kernels

    load_kernels()  # here, once, before the workers: they load them from the cache
    progress = Progress("accuracy", len(jobs), "runs", show=show)
    with LocalExecutor(workers) as pool:  # supervised: its workers die with this process
        results = dict(zip(jobs, pool.map(_job, jobs, progress)))
    reference_figures = {}
    for key in HEADLINE_RUNS:
        reference_figures.update({f"{key}: {k}": v for k, v in results[("headline", reference, key)][0].items()})
    rows = []
    for h in ladder:
        errors: dict[str, float] = {}
        for measure in ("precession_rate", "nutation_frequency", "nutation_amplitude", "spin_drift"):
            errors[measure] = max(results[("gyro", h, i)][measure] for i in (1, 2))
        errors["heave_frequency"] = results[("heave", h, None)]
        errors["energy"] = results[("energy", h, None)]
        figures, seconds_per_s = {}, {}
        for key in HEADLINE_RUNS:
            values, seconds_per_s[key] = results[("headline", h, key)]
            figures.update({f"{key}: {k}": v for k, v in values.items()})
        rel, db = [], []
        for name, value in figures.items():
            ref = reference_figures[name]
            (db if name.endswith(" Hz]") else rel).append(
                abs(value - ref) if name.endswith(" Hz]") else abs(value / ref - 1.0) if ref else abs(value)
            )
        errors["headline"] = max(rel)
        errors["headline_db"] = max(db) if db else 0.0
        failed = [k for k, gate in GATES.items() if not errors[k] <= gate.limit]
        rows.append(
            {
                "timestep_s": h,
                "steps_per_control_period": round(1e-3 / h),
                "errors": errors,
                "failed_gates": failed,
                "figures": figures,
                "wall_s_per_simulated_s": seconds_per_s,
            }
        )
    holding = [r["timestep_s"] for r in rows if not r["failed_gates"]]
    return {
        "ladder_s": list(ladder),
        "reference_timestep_s": reference,
        "reference_figures": reference_figures,
        "nutation_hz": {str(i): results[("gyro", ladder[0], i)]["nutation_hz"] for i in (1, 2)},
        "gates": {k: {"limit": g.limit, "unit": g.unit, "reason": g.reason} for k, g in GATES.items()},
        "rows": rows,
        "recommended_timestep_s": max(holding) if holding else None,
    }


# The table's columns: measure -> heading (its unit in GATES).
HEADINGS = {
    "precession_rate": "precession",
    "nutation_frequency": "nut. freq.",
    "nutation_amplitude": "nut. decay",
    "spin_drift": "spin drift",
    "heave_frequency": "heave freq.",
    "energy": "energy",
    "headline": "headline",
    "headline_db": "isolation",
}


def table(result: dict) -> str:
    """The study as a console table: each measure's error per timestep, * where a gate fails."""
    measures = list(GATES)
    head = f"{'h [s]':>11} {'steps':>6} " + " ".join(f"{HEADINGS[m]:>12}" for m in measures) + "  wall s/sim s"
    units = f"{'':>11} {'per ms':>6} " + " ".join(f"{GATES[m].unit[:12]:>12}" for m in measures)
    gates = f"{'gate':>11} {'':>6} " + " ".join(f"{GATES[m].limit:>11.0e} " for m in measures)
    lines = [head, units, gates]
    for r in result["rows"]:
        cells = " ".join(f"{r['errors'][m]:>11.2e}{'*' if m in r['failed_gates'] else ' '}" for m in measures)
        lines.append(
            f"{r['timestep_s']:>11.4e} {r['steps_per_control_period']:>6} {cells} "
            f"{r['wall_s_per_simulated_s']['battlefield']:>10.2f}"
        )
    lines.append(
        "errors: precession, nutation frequency, heave frequency and energy against their closed forms; nutation "
        "decay (free, friction off) per second; spin drift over 1 s; headline figures and isolation [dB] against "
        f"the reference run at {result['reference_timestep_s']:.4g} s"
    )
    lines.append(
        "wall s/sim s: the battlefield run's wall seconds per simulated second, beside the study's other jobs "
        "(indicative; speeds are gyromj bench's)"
    )
    if any(r["failed_gates"] for r in result["rows"]):
        lines.append("* the gate fails")
    best = result["recommended_timestep_s"]
    lines.append(
        f"largest timestep holding every gate: {best:.6g} s" if best else "no timestep of the ladder holds every gate"
    )
    return "\n".join(lines)


def figure(result: dict, path: Path) -> None:
    """Each measure's error over its gate against the timestep (log-log); the gate at 1."""
    from gyromj.figures import subplots

    h = np.array([r["timestep_s"] for r in result["rows"]])
    fig, ax = subplots(figsize=(10, 5), layout="constrained")
    for name, gate in GATES.items():
        ratio = np.array([max(r["errors"][name], 1e-30) for r in result["rows"]]) / gate.limit
        ax.loglog(h * 1e3, ratio, "o-", label=f"{name}\n(gate {gate.limit:g}, {gate.unit})")
    ax.axhline(1.0, color="k", lw=1.5, ls="--")
    ax.text(h[0] * 1e3, 1.15, "gate", fontsize=9)
    best = result["recommended_timestep_s"]
    if best:
        ax.axvline(best * 1e3, color="tab:green", lw=1, ls=":")
        ax.text(best * 1e3, 2.0, f" chosen: {best * 1e3:.4g} ms", color="tab:green", fontsize=9)
    ax.set_xticks(h * 1e3, [f"{v:.4g}" for v in h * 1e3])
    ax.minorticks_off()
    ax.set_xlabel("physics timestep h [ms] (RK4), control period 1 ms")
    ax.set_ylabel("error / gate [-]")
    ax.set_title("Accuracy of the physics timestep: every measure against its gate (above 1 fails)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(True, which="major", alpha=0.3)
    fig.savefig(path, dpi=110)


def parse_ladder(text: str) -> tuple[float, ...]:
    """--ladder: comma-separated timesteps in seconds, each a whole fraction 1 ms / n of the control period
    (given to 1e-4, as 1.66667e-4; taken as 1 ms / n exactly), from 1e-6 s (sim.timestep's own bound)."""
    entries = [v.strip() for v in text.split(",")]
    if not any(entries):
        raise ValueError("--ladder: give at least one timestep")
    if not all(entries):
        raise ValueError(f"--ladder: {text!r} has an empty entry")
    try:
        values = [float(v) for v in entries]
    except ValueError:
        raise ValueError(f"--ladder: {text!r} is not a comma-separated list of timesteps in seconds") from None
    ladder = []
    for h in values:
        if not (0 < h <= 1e-3 and math.isfinite(h)):
            raise ValueError(f"--ladder: {h!r} s is not a timestep between 0 and the 1 ms control period")
        if h < 1e-6:
            raise ValueError(f"--ladder: {h!r} s is below the smallest timestep, 1e-06 s")
        n = round(1e-3 / h)
        if abs(n * h / 1e-3 - 1.0) > 1e-4:
            raise ValueError(f"--ladder: {h!r} s does not divide the 1 ms control period into whole steps")
        if 1e-3 / n in ladder:
            raise ValueError(f"--ladder: {h!r} s is given twice")
        ladder.append(1e-3 / n)
    return tuple(ladder)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``gyromj accuracy``'s options: the command line parses them, then calls :func:`run`."""
    from gyromj.outputs import FORCE_INTO_FOLDER

    parser.add_argument("--ladder", default=",".join(f"{h:.6g}" for h in LADDER), metavar="H,H,...",
                        help="timesteps [s], each dividing the 1 ms control period (default: %(default)s)")  # fmt: skip
    parser.add_argument("--workers", type=int, default=2, help="local processes (default 2)")
    parser.add_argument("--out", metavar="DIR", help="write accuracy.json and accuracy.png to DIR (created)")
    parser.add_argument("--force", action="store_true", help=FORCE_INTO_FOLDER)


def run(args: argparse.Namespace) -> int:
    """``gyromj accuracy``: the study on the parsed arguments, its table printed (0, or ValueError on bad input)."""
    from gyromj.outputs import check_folder, replacing_folder
    from gyromj.progress import note

    ladder = parse_ladder(args.ladder)
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    out = check_folder(args.out, "--out", args.force) if args.out is not None else None
    start = time.perf_counter()
    result = study(ladder, args.workers)
    result["wall_s"] = time.perf_counter() - start
    print(table(result))
    if out is not None:
        with replacing_folder(out, args.force, tell=note) as folder:
            (folder / "accuracy.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
            figure(result, folder / "accuracy.png")
        print(f"wrote {out / 'accuracy.json'} and {out / 'accuracy.png'}")
    return 0
