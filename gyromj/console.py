"""What ``gyromj run`` prints: a run's summary in lines a person reads (figures with frames and units)."""

from __future__ import annotations

from gyromj.summary import NO_ROTOR, GyroDriftFigures, PeakFigures, RunSummary

STATE_SOURCES = {
    "ideal": "the ideal sensors",
    "sensors": "the realisable sensors, unfiltered",
    "estimator": "the Kalman filter",
}


def summary_lines(summary: RunSummary) -> list[str]:
    from gyromj.controllers.feedback import ControlFigures
    from gyromj.excitation import ExcitationFigures
    from gyromj.salvo import SalvoFigures
    from gyromj.statistics import LauncherFigures, StabilisationFigures

    lines = [
        f"scenario {summary.scenario} (seed {summary.seed})",
        f"  simulated {summary.sim_time_s:.3f} s in {summary.wall_time_s:.2f} s of wall time "
        f"({summary.realtime_factor:.2f}x real time, {summary.physics_steps} steps)"
        + ("; INTERRUPTED: every figure below is of this part of the run" if summary.interrupted else ""),
    ]
    peaks = summary.part(PeakFigures)
    if peaks is not None:
        lines.append(
            "  peak joint angles [mrad] (platform from level, gyro gimbals from their null, launcher from its static "
            "equilibrium): " + ", ".join(f"{k} {1e3 * v:.3g}" for k, v in peaks.angle_rad.items())
        )
        lines.append("  peak torques [N m]: " + ", ".join(f"{k} {v:.3g}" for k, v in peaks.torque_nm.items()))
    control = summary.part(ControlFigures)
    if control is None:  # said, not left to guess: a scenario file without [control] runs so
        lines.append(
            "  control off (control.mode = 'none', also the default of a scenario file without a [control] "
            "section): the correction motors apply nothing; --set control.mode=both for the paper's control"
        )
    if control is not None:
        if control.mode == "feedforward":  # the programmed control alone: no LQR acts (its gains go unused)
            line = "  control feedforward only (programmed control, no LQR correction): "
        else:
            line = f"  control {control.mode} ({control.lqr_design} LQR, weights {control.lqr_weights}): "
        line += f"ITAE {control.itae_rad_s2:.3g} rad s^2"
        if control.settling_time_s is not None:
            line += f", settled to 2 % at {control.settling_time_s:.3f} s"
        elif control.settling_reason and "not settled" in control.settling_reason:
            line += ", not settled to 2 % of the initial error by the end"
        if control.tracking_error_rel is not None:
            line += f", tracking error {100 * control.tracking_error_rel:.2f} % of the cone"
        saturated = {k: v for k, v in control.saturation_fraction.items() if v > 0}
        line += f", saturated: {saturated or 'never'}"
        lines.append(line)
        error = control.estimation_rms_error_rad
        if error is not None:
            axes = ", ".join(f"{k} {1e3 * v:.3g}" for k, v in error.items() if k != "total")
            lines.append(
                f"  state from {STATE_SOURCES[control.state_source]}: platform attitude used minus true, "
                f"rms {1e3 * error['total']:.3g} mrad ({axes})"
            )
    stab = summary.part(StabilisationFigures)
    if stab is not None:
        lines.append(
            f"  platform inertial attitude error: rms {1e3 * stab.platform_rms_error_rad:.3g} mrad, "
            f"peak {1e3 * stab.platform_peak_error_rad:.3g} mrad; "
            f"pedestal rms inertial angle {1e3 * stab.pedestal_rms_angle_rad:.3g} mrad"
        )
        label = "closed loop" if control is not None else "control off"
        runs = [(label, stab)] + ([("control off", stab.control_off)] if stab.control_off is not None else [])
        if stab.control_off is not None:
            lines.append(
                f"  control off (same seed): platform inertial attitude error rms "
                f"{1e3 * stab.control_off.platform_rms_error_rad:.3g} mrad"
            )
        elif stab.control_off_error:
            lines.append(f"  control off: not measured (the companion failed: {stab.control_off_error})")
        for name, figures in runs:
            if figures.isolation_db:
                points = ", ".join(f"{f} Hz {v:+.1f}" for f, v in figures.isolation_db.items())
                lines.append(f"  isolation {name} [dB]: {points}")
            elif figures.isolation_reason:
                lines.append(f"  isolation {name}: not measured ({figures.isolation_reason})")
    drift = summary.part(GyroDriftFigures)
    if drift is not None and drift.rad_per_min is not None:
        lines.append(
            "  rotor spin axes' drift in space [mrad/min]: "
            + ", ".join(f"{k} {1e3 * v:.3g}" for k, v in drift.rad_per_min.items())
        )
    elif drift is not None and drift.reason != NO_ROTOR:
        lines.append(f"  rotor spin axes' drift in space: not measured ({drift.reason})")
    salvo = summary.part(SalvoFigures)
    if salvo is not None:
        for launch in salvo.launches:
            if launch.state == "latched":
                fate = f"not fired (scheduled at {launch.release_time_s:.3f} s, after the run's end)"
            elif launch.state == "on_rail":
                fate = f"released at {launch.release_time_s:.3f} s, still on the rail at the run's end"
            else:
                fate = (
                    f"released at {launch.release_time_s:.3f} s, left the rail at {launch.exit_time_s:.3f} s, "
                    f"{launch.exit_speed_m_s:.2f} m/s"
                )
            lines.append(f"  {launch.missile}: {fate}")
    launcher = summary.part(LauncherFigures)
    if launcher is not None:
        seeds = list(launcher.per_seed or {})
        over = f" (mean over seeds {', '.join(seeds)}, +- spread)" if len(seeds) > 1 else ""
        lines.append(f"  launcher angular acceleration std [rad/s^2, body axes]{over}:")
        for body in ("pedestal", "turret"):
            parts = []
            for axis in ("pitch", "tilt"):
                value = launcher.sigma[f"{body}_{axis}"]
                spread = (launcher.spread or {}).get(f"{body}_{axis}")
                if value is None:
                    parts.append(f"{axis} not measured")
                else:
                    parts.append(f"{axis} {value:.4g}" + (f" +- {spread:.2g}" if spread is not None else ""))
            lines.append(f"    {body}: " + ", ".join(parts))
        if launcher.reason:
            lines.append(f"    ({launcher.reason})")
    excitation = summary.part(ExcitationFigures)
    if excitation is not None:
        lines.append(
            f"  pedestal inertial angular acceleration std [rad/s^2, world axes]: pitch {excitation.pitch:.4g}, "
            f"tilt {excitation.tilt:.4g}"
        )
    return lines


def log_lines(summary: RunSummary) -> list[str]:
    """Each log file of the run with its state."""
    from gyromj.study import CompanionFigures

    lines = []
    if summary.log is not None:
        lines.append(f"  log {summary.log.state}: {summary.log.path}")
    companions = summary.part(CompanionFigures)
    for record in companions.runs if companions is not None else ():
        if record.log is not None:
            line = f"  companion {record.label} log {record.log.state}: {record.log.path}"
        else:
            line = f"  companion {record.label}: no log"
        lines.append(line + (f" ({record.error})" if record.error else ""))
    return lines
