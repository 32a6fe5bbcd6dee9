"""PNG figures of a logged run, the ones a reader of the paper looks for (``gyromj plot``).

* ``platform.png``: platform inertial angles and rates (paper Figs. 13-14, 17-18);
* ``gyros.png``: gyro gimbal angles and rates (Fig. 15);
* ``correction_moments.png``: correction-motor torques, applied, feedforward and correction (Figs. 16, 20);
* ``launcher_accelerations.png``: pedestal and turret inertial angular accelerations in pitch and tilt
  with their standard deviations (Figs. 6-7);
* ``platform_path.png``: the platform's (yaw, pitch) path against the reference (Fig. 19);
* ``isolation.png``: the isolation ratio (platform over pedestal inertial rate), closed loop and with
  control off, 0.5-50 Hz, from the run's summary (when the run measured it).

And the figures of ``gyromj compare`` (:func:`plot_compare`) and ``gyromj linearize --bode``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gyromj.figures import subplots
from gyromj.logread import decoded, number, read_series, shown
from gyromj.mcaplog import METADATA_SUMMARY
from gyromj.names import CORRECTION_MOTORS

TOPICS = ["/platform/state", "/gyros/state", "/motors/torque", "/launcher/state"]
MRAD = 1e3


# Beyond this many samples a trace is drawn as its envelope (min and max per column of the figure): a
# 60 s run at 1 kHz otherwise paints a solid band.
ENVELOPE_ABOVE = 4000
ZOOM_ABOVE_S = 10.0  # a longer run's correction moments get a zoomed window beside the whole


def _trace(ax, t: np.ndarray, y: np.ndarray, style: str = "-", label: str | None = None, **kw) -> None:
    """y(t), or for long series its envelope per bin plus the bin means."""
    if len(t) <= ENVELOPE_ABOVE:
        ax.plot(t, y, style, label=label, **kw)
        return
    bins = ENVELOPE_ABOVE // 4
    edges = np.linspace(0, len(t), bins + 1).astype(int)
    lo = np.minimum.reduceat(y, edges[:-1])
    hi = np.maximum.reduceat(y, edges[:-1])
    mid = np.add.reduceat(y, edges[:-1]) / np.diff(edges)
    tc = np.add.reduceat(t, edges[:-1]) / np.diff(edges)
    kw.setdefault("lw", 0.8)
    (line,) = ax.plot(tc, mid, style, label=f"{label} (mean and range per {t[-1] / bins * 1e3:.0f} ms)"
                      if label else None, **kw)  # fmt: skip
    ax.fill_between(tc, lo, hi, color=line.get_color(), alpha=0.25, lw=0)


def _zoom_window(t: np.ndarray, y: np.ndarray, width: float = 1.0) -> tuple[float, float]:
    """The width-second window around the largest |y| (where a long run's torques peak)."""
    k = int(np.argmax(np.abs(y)))
    start = min(max(t[k] - width / 2, t[0]), max(t[-1] - width, t[0]))
    return start, start + width


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def plot_log(log: Path, out_dir: Path) -> list[Path]:
    """Draw the figures of one log into out_dir; returns the files written."""
    info, series = read_series(log, TOPICS)
    out_dir.mkdir(parents=True, exist_ok=True)
    missing = [t for t in TOPICS if t not in series]
    if missing:
        raise ValueError(f"{log}: no messages on {', '.join(missing)}; is it a gyromj log?")
    # the log's metadata as written, any value in an unexpected form (another program's log) left out
    run = info.metadata.get("gyromj.run", {})
    run = run if isinstance(run, dict) else {}
    hz = number(run.get("signal_rate_hz"))
    rate = f", sampled at {hz:g} Hz" if hz is not None else ""
    title = f"{shown(run.get('scenario', log.stem), 60)}{rate}" + ("" if info.closed else " (log not closed)")
    written = []

    p = series["/platform/state"]
    fig, ax = subplots(2, 1, figsize=(8, 6), sharex=True)
    for key, label in (("roll", "φ_p roll"), ("pitch", "ϑ_p pitch"), ("yaw", "ψ_p yaw")):
        _trace(ax[0], p["t"], MRAD * p[key], label=label)
        _trace(ax[1], p["t"], MRAD * p[f"{key}_rate"], label=label)
    ax[0].set_ylabel("inertial angle [mrad] (world frame)")
    ax[1].set_ylabel("inertial rate [mrad/s]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend(loc="upper right")
    ax[0].set_title(f"{title}: platform")
    written.append(_save(fig, out_dir / "platform.png"))

    g = series["/gyros/state"]
    fig, ax = subplots(2, 1, figsize=(8, 6), sharex=True)
    for key in ("gyro1_outer", "gyro1_inner", "gyro2_outer", "gyro2_inner"):
        _trace(ax[0], g["t"], MRAD * g[key], label=key)
        _trace(ax[1], g["t"], MRAD * g[f"{key}_rate"], label=key)
    ax[0].set_ylabel("gimbal angle [mrad] (joint)")
    ax[1].set_ylabel("gimbal rate [mrad/s]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[0].set_title(f"{title}: gyroscopes")
    written.append(_save(fig, out_dir / "gyros.png"))

    m = series["/motors/torque"]
    long_run = m["t"][-1] - m["t"][0] > ZOOM_ABOVE_S  # by its length, whatever its sampling rate
    rows = 4 if long_run else 2
    fig, ax = subplots(rows, 1, figsize=(8, 3 * rows), sharex=not long_run)
    window = _zoom_window(m["t"], m["platform_yaw.applied"]) if long_run else None
    for name in CORRECTION_MOTORS:
        row = 0 if name.startswith("platform") else 1
        _trace(ax[row], m["t"], m[f"{name}.applied"], label=f"{name} applied")
        if long_run:
            inside = (m["t"] >= window[0]) & (m["t"] <= window[1])
            ax[row + 2].plot(m["t"][inside], m[f"{name}.applied"][inside], label=f"{name} applied")
        elif np.any(m[f"{name}.correction"]):
            ax[row].plot(m["t"], m[f"{name}.correction"], "--", label=f"{name} correction")
    ax[0].set_ylabel("platform motors [N m]")
    ax[1].set_ylabel("gyro torquers [N m]")
    if long_run:
        ax[2].set_ylabel("platform motors [N m]")
        ax[3].set_ylabel("gyro torquers [N m]")
        ax[2].set_title(f"zoom: {window[0]:.2f}-{window[1]:.2f} s, around the largest platform torque", fontsize=9)
    ax[-1].set_xlabel("t [s]")
    for a in ax:
        a.legend(loc="upper right", fontsize=7)
    ax[0].set_title(f"{title}: correction moments")
    written.append(_save(fig, out_dir / "correction_moments.png"))

    summary = decoded(info.metadata.get(METADATA_SUMMARY, {}))
    launcher = series["/launcher/state"]
    moves = any(np.any(launcher[f"{b}.{a}_acc"]) for b in ("pedestal", "turret") for a in ("pitch", "tilt"))
    if moves:  # a fixed base has no launcher motion to draw
        fig, ax = subplots(2, 2, figsize=(10, 6), sharex=True)
        for col, body in enumerate(("pedestal", "turret")):
            for row, axis in enumerate(("pitch", "tilt")):
                values = launcher[f"{body}.{axis}_acc"]
                _trace(ax[row, col], launcher["t"], values, lw=0.6)
                key = f"sigma_accel_{body}_{axis}_rad_s2"
                if number(summary.get(key)) is not None:  # the run's own figure (gyromj.statistics)
                    label = f"run's σ = {number(summary[key]):.3g} rad/s² (body axes, filtered, launch window)"
                else:
                    label = f"σ = {np.std(values):.3g} rad/s² (world axes, raw, whole log)"
                ax[row, col].set_title(f"{body} {axis}: {label}", fontsize=9)
                ax[row, col].set_ylabel("angular acceleration [rad/s²]")
        for a in ax[1]:
            a.set_xlabel("t [s]")
        fig.suptitle(f"{title}: launcher inertial angular accelerations as logged (world axes)")
        written.append(_save(fig, out_dir / "launcher_accelerations.png"))

    fig, ax = subplots(figsize=(6, 6))
    ax.plot(MRAD * p["reference.yaw"], MRAD * p["reference.pitch"], "k--", label="reference")
    ax.plot(MRAD * p["yaw"], MRAD * p["pitch"], label="platform")
    ax.set_xlabel("ψ_p yaw [mrad]")
    ax.set_ylabel("ϑ_p pitch [mrad]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend()
    ax.set_title(f"{title}: platform path")
    written.append(_save(fig, out_dir / "platform_path.png"))
    curve = _isolation_curve(summary.get("isolation_curve_db"))
    if curve:
        mode = summary.get("control_mode") if isinstance(summary.get("control_mode"), str) else None
        written.append(
            plot_isolation(curve, title, out_dir / "isolation.png", f"control {mode}" if mode else "control off")
        )
    return written


def _isolation_curve(curve) -> dict | None:
    """The summary's isolation curve if it is one gyromj writes (numbers over one frequency grid), else None."""
    if not isinstance(curve, dict) or not isinstance(curve.get("frequency_hz"), list) or not curve["frequency_hz"]:
        return None
    n = len(curve["frequency_hz"])
    for key in ("frequency_hz", "isolation_db", "control_off_db"):
        values = curve.get(key)
        if key == "control_off_db" and not values:
            continue
        numbers = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values or ())
        if not isinstance(values, list) or len(values) != n or not numbers:
            return None
    return curve


def plot_isolation(curve: dict, title: str, path: Path, label: str = "closed loop") -> Path:
    """The isolation ratio in dB against frequency, of the run (label: its control mode) and, if
    measured, of its control-off companion."""
    f = np.asarray(curve["frequency_hz"])
    fig, ax = subplots(figsize=(8, 5))
    ax.semilogx(f, curve["isolation_db"], "o-", ms=3, label=label)
    if curve.get("control_off_db"):
        ax.semilogx(f, curve["control_off_db"], "s--", ms=3, label="control off (same seed)")
    ax.axhline(-20.0, color="k", lw=0.8, ls=":", label="-20 dB")
    ax.set_xlim(0.5, 50.0)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("platform / pedestal inertial rate [dB]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title(f"{title}: isolation (Welch)")
    return _save(fig, path)


def disturbance_rejection(lin, gains, freqs_hz: np.ndarray, base_joint: str, platform_joint: str) -> np.ndarray:
    """The complex ratio platform inertial rate / base rate over freqs for a sinusoidal base rotation,
    closed loop with the controller's inertial feedback (see closed_loop_with_base): its magnitude is the
    rejection, its angle the platform's phase against the base [rad]."""
    from gyromj.controllers.linearize import closed_loop_with_base

    loop = closed_loop_with_base(lin, gains.K)
    col = list(loop["base"]).index(base_joint)
    row = lin.state_names.index(f"{platform_joint}_rate")
    n = loop["A_cl"].shape[0]
    out = []
    for f in freqs_hz:
        jw = 2j * np.pi * f  # base rate r: angle r / jw, acceleration jw r
        g = loop["G_angle"][:, col] / jw + loop["G_rate"][:, col] + loop["G_acc"][:, col] * jw
        x = np.linalg.solve(jw * np.eye(n) - loop["A_cl"], g)
        out.append(x[row] + 1.0)  # inertial rate = joint rate + base rate
    return np.array(out)


def plot_disturbance_rejection(lin, gains, out_dir: Path) -> list[Path]:
    """Per platform axis with a base motion, the closed-loop disturbance rejection as a Bode plot:
    magnitude [dB] and phase [deg] against frequency."""
    out_dir.mkdir(parents=True, exist_ok=True)
    freqs = np.logspace(np.log10(0.1), np.log10(200.0), 400)
    base = lin.meta["disturbance_names"][: len(lin.meta["disturbance_names"]) // 3]
    written = []
    for base_joint in base:
        axis = base_joint.rsplit("_", 1)[-1]
        platform_joint = {"pitch": "platform_pitch", "tilt": "platform_roll"}.get(axis)
        if platform_joint is None:
            continue
        ratio = disturbance_rejection(lin, gains, freqs, base_joint, platform_joint)
        fig, (magnitude, phase) = subplots(2, 1, figsize=(7, 6), sharex=True)
        magnitude.semilogx(freqs, 20 * np.log10(np.abs(ratio)))
        magnitude.set_ylabel("magnitude [dB]")
        magnitude.set_title(f"{base_joint} to {platform_joint} inertial rate, closed loop ({gains.design} LQR)")
        phase.semilogx(freqs, np.degrees(np.unwrap(np.angle(ratio))))
        phase.set_ylabel("phase against the base [deg]")
        phase.set_xlabel("frequency [Hz]")
        for ax in (magnitude, phase):
            ax.grid(True, which="both", alpha=0.3)
        written.append(_save(fig, out_dir / f"rejection_{platform_joint}.png"))
    return written


def plot_compare(trajectories, rms, names, out: Path, validity: float) -> list[Path]:
    """gyromj compare's figures: each case's platform angles by model, and the error against amplitude.
    A model that diverges is drawn until it leaves the others' scale, and labelled so; the axes keep the
    scale of the nonlinear run and the models that follow it."""
    written = []
    for (amplitude, loop), (t, runs) in trajectories.items():
        fig, ax = subplots(3, 1, figsize=(8, 8), sharex=True)
        for row, joint in enumerate(("platform_roll", "platform_pitch", "platform_yaw")):
            i = names.index(joint)
            reference = np.abs(runs["nonlinear"][:, i])
            scale = max(float(np.nanmax(reference)), 1e-9)
            for model, style in (("nonlinear", "-"), ("engine", "--"), ("paper", ":")):
                y = MRAD * runs[model][:, i]
                off = ~np.isfinite(y) | (np.abs(y) > 5 * MRAD * scale)
                label = model
                if off.any():
                    label += f" (diverges: off scale from t = {t[np.argmax(off)]:.3f} s)"
                    y = np.where(np.cumsum(off) > 0, np.nan, y)
                ax[row].plot(t, y, style, label=label)
            ax[row].set_ylim(-1.5 * MRAD * scale, 1.5 * MRAD * scale)
            ax[row].set_ylabel(f"{joint} [mrad]")
        ax[0].legend(loc="upper right", fontsize=8)
        ax[-1].set_xlabel("t [s]")
        ax[0].set_title(f"{loop.replace('_', ' ')}, platform released {amplitude:g} rad off (joint angles)")
        path = out / f"trajectories-{loop}-{amplitude:g}.png"
        written.append(_save(fig, path))
    fig, ax = subplots(figsize=(7, 5))
    for key, values in rms.items():
        amps = sorted(float(a) for a in values)
        kept = [a for a in amps if values[repr(a)] is not None]  # a diverged linear loop has no figure
        gone = [a for a in amps if values[repr(a)] is None]
        label = key.replace("_", " ") + (f" (diverged at {', '.join(f'{a:g}' for a in gone)} rad)" if gone else "")
        if kept:
            ax.loglog(kept, [max(values[repr(a)], 1e-12) for a in kept], "o-", label=label)
    ax.axhline(validity, color="k", ls=":", lw=0.8, label=f"{100 * validity:g} %")
    ax.set_xlabel("initial displacement [rad]")
    ax.set_ylabel("rms difference / rms signal (angles)")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    path = out / "error_vs_amplitude.png"
    written.append(_save(fig, path))
    return written
