"""Companion runs: the extra seeds and the control-off baseline behind a run's statistics.

A scenario's ``[study]`` asks for them: ``seeds = 5`` runs seeds seed .. seed+4 and reports the
launcher's figures as their mean and spread (the sample standard deviation over the seeds);
``control_off_baseline = true`` runs the same seed with control.mode = none and reports its isolation
beside the closed loop's. The companions run in worker processes (spawned, one per core) while the
primary run goes on in the calling process (gyromj.executor's local workers); each writes its own MCAP
log beside the primary's.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from gyromj.executor import LocalExecutor
from gyromj.scenario import Scenario, validate
from gyromj.statistics import LauncherVibration

CONTROL_OFF = "control-off"


def companions(s: Scenario) -> dict[str, Scenario]:
    """The companion runs a scenario asks for, by label (``seed3``, ``control-off``)."""
    out: dict[str, Scenario] = {}
    for k in range(1, s.study.seeds):
        out[f"seed{s.seed + k}"] = s.model_copy(update={"seed": s.seed + k})
    if s.study.control_off_baseline and s.control.mode != "none":
        out[CONTROL_OFF] = s.model_copy(update={"control": s.control.model_copy(update={"mode": "none"})})
    return out


def companion_log_path(primary: Path, label: str) -> Path:
    return primary.with_name(f"{primary.stem}.{label}{primary.suffix}")


def run_logged(raw: dict[str, Any], log_path: str | None, source: str, force: bool) -> dict[str, Any]:
    """Validate a dumped scenario, run it (logged to log_path when given) and return its summary: the
    unit of work that companion runs and sweeps send to worker processes."""
    from gyromj.mcaplog import McapLog
    from gyromj.model import build
    from gyromj.simulate import run

    s = validate(raw)
    scene = build(s)
    log = McapLog(scene, Path(log_path), scenario_source=source, force=force) if log_path else None
    try:
        result = run(s, scene=scene, observers=[log] if log else [])
    except BaseException as exc:
        if log is not None:
            log.close({"diverged": str(exc)})
        raise
    if log is not None:
        result.summary["log"] = log_path
        log.close(result.summary)
    return result.summary


class Companions:
    """Starts the companion runs on local worker processes and gathers their summaries."""

    def __init__(self, s: Scenario, primary_log: Path | None, source: str, force: bool = False):
        self.runs = companions(s)
        self.futures: dict[str, Any] = {}
        self.executor: LocalExecutor | None = None
        if not self.runs:
            return
        self.executor = LocalExecutor(min(len(self.runs), os.cpu_count() or 1))
        for label, c in self.runs.items():
            path = str(companion_log_path(primary_log, label)) if primary_log is not None else None
            raw = c.model_copy(update={"sim": c.sim.model_copy(update={"progress": False})}).model_dump(by_alias=True)
            text = source + f"\n# companion run {label}: seed {c.seed}, control.mode {c.control.mode}\n"
            self.futures[label] = self.executor.submit(run_logged, raw, path, text, force)

    def cancel(self) -> None:
        if self.executor is not None:
            self.executor.close(cancel=True)

    def gather(self) -> dict[str, dict[str, Any]]:
        """Each companion's summary, or {"error": ...} for one that failed."""
        results: dict[str, dict[str, Any]] = {}
        for label, future in self.futures.items():
            try:
                results[label] = future.result()
            except Exception as exc:  # one failed companion does not lose the others
                results[label] = {"error": f"{type(exc).__name__}: {exc}"}
        if self.executor is not None:
            self.executor.close()
        return results


def merge(s: Scenario, primary: dict[str, Any], results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The primary summary with the companions' figures folded in (see the module's docstring)."""
    out = dict(primary)
    out["companion_runs"] = {
        label: {"seed": r.get("seed"), "log": r.get("log"), "error": r.get("error")} for label, r in results.items()
    }
    keys = [f"sigma_accel_{k}_rad_s2" for k in LauncherVibration.KEYS]
    if keys[0] in primary:
        runs = [primary] + [r for label, r in results.items() if label != CONTROL_OFF and "error" not in r]
        out["launcher_per_seed"] = {str(r["seed"]): {key: r[key] for key in keys} for r in runs}
        for key in keys:
            values = np.array([r[key] for r in runs])
            out[key] = float(values.mean())
            out[f"{key}_spread"] = float(values.std(ddof=1)) if len(values) > 1 else 0.0
    off = results.get(CONTROL_OFF)
    if off is not None and "error" not in off:
        out["isolation_db_control_off"] = off["isolation_db"]
        out["platform_rms_error_rad_control_off"] = off["platform_rms_error_rad"]
        curve = dict(out.get("isolation_curve_db") or {})
        curve["control_off_db"] = off["isolation_curve_db"]["isolation_db"]
        out["isolation_curve_db"] = curve
    return out
