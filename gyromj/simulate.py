"""The headless run loop: it steps the physics and calls the run's components; it knows no task.

Every control period ``ctrl_dt`` the loop computes the forward quantities at the current state
(``mj_forward``: sensors, positions), calls each component's ``before_step`` (see
:mod:`gyromj.components`), then advances the physics by ``ctrl_dt / timestep`` steps with
``mj_step(m, d, nstep=k)`` (no Python runs per physics step), checks that the physics has not diverged,
and calls each ``after_step``. (``mj_step`` leaves the sensors at the state before its last step, hence
the one extra forward pass per control period.)
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from gyromj import compiled
from gyromj.compiled import njit, warm_up_with
from gyromj.errors import PhysicsError
from gyromj.model import Scene, engine_warnings
from gyromj.summary import RunSummary

# MuJoCo warnings that mean the state can no longer be trusted.
FATAL_WARNINGS = np.array(
    [
        mujoco.mjtWarning.mjWARN_BADQACC,
        mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADCTRL,
        mujoco.mjtWarning.mjWARN_INERTIA,
    ],
    dtype=int,
)


@dataclass
class RunResult:
    """What a run returns: its summary, the scene and the final state; pedestal_record: where the
    pedestal's recording landed when one was asked for (FILE, or FILE.partial beside an existing one when
    the run did not complete), else None."""

    summary: RunSummary
    scene: Scene
    data: mujoco.MjData
    pedestal_record: Path | None = None

    @property
    def interrupted(self) -> bool:
        return self.summary.interrupted


def new_fatal_warning(counts: np.ndarray, seen: np.ndarray, qvel: np.ndarray) -> int:
    """The divergence check of a control period: the first fatal MuJoCo warning raised since ``seen`` (its
    number), -2 if the velocities are not finite, -1 if neither. (MuJoCo resets the state on a bad
    acceleration, so the warning counter is what tells.) counts, qvel: the data's own arrays."""
    return fatal_warning_since(counts, seen, FATAL_WARNINGS, qvel)


def divergence(data: mujoco.MjData, warning: int, t_before: float) -> PhysicsError:
    """The error of a failed divergence check (warning: what new_fatal_warning returned)."""
    if warning >= 0:
        return PhysicsError(
            f"physics diverged in the control period starting at t = {t_before:.4f} s: MuJoCo warning "
            f"{mujoco.mjtWarning(warning).name} (info {data.warning[warning].lastinfo})",
            t_before,
        )
    return PhysicsError(f"physics diverged at t = {data.time:.4f} s: non-finite state", data.time)


def loop(
    scene: Scene,
    data: mujoco.MjData,
    components: Sequence[object],
    duration: float,
    stop: Callable[[], bool] | None = None,
    *,
    forward: Callable = mujoco.mj_forward,
    step: Callable = mujoco.mj_step,
    check: Callable = new_fatal_warning,
) -> RunSummary:
    """Run ``duration`` seconds of simulated time from ``data`` and return the summary of the components'
    parts. stop(): polled once per control period; a True ends the run early (marked ``interrupted``).
    Raises PhysicsError if the physics diverges; every component's ``end()`` is called in any case.
    forward, step, check: the engine's forward pass and steps and the divergence check (gyromj bench
    passes timed ones; the loop itself reads no clock per period)."""
    m = scene.model
    s = scene.scenario
    steps = s.steps_per_control
    n_control = math.ceil(round(duration / s.sim.ctrl_dt, 9))  # the last period may end past duration

    def hooks(name: str) -> list[Callable]:
        return [getattr(c, name) for c in components if callable(getattr(c, name, None))]

    before, after = hooks("before_step"), hooks("after_step")
    counts, qvel = data.warning.number, data.qvel  # views of the data's arrays, read each period
    seen = counts.copy()
    interrupted = False
    compiled.warm_up()  # (loaded, or compiled on a machine's first run, before the clock starts)
    heard = contextlib.ExitStack()
    warned = heard.enter_context(engine_warnings())
    try:
        for start in hooks("start"):
            start(scene, data)
        wall_start = time.perf_counter()
        for _ in range(n_control):
            if stop is not None and stop():
                interrupted = True
                break
            forward(m, data)
            for call in before:
                call(data)
            t_before = data.time
            step(m, data, nstep=steps)
            warning = check(counts, seen, qvel)
            if warning != -1:
                raise divergence(data, warning, t_before)
            for call in after:
                call(data)
        wall = time.perf_counter() - wall_start
    except PhysicsError:
        warned.clear()  # the error names the warning: MuJoCo's own lines would repeat it
        raise
    finally:
        heard.close()
        for end in hooks("end"):
            end()
    parts = tuple(p for p in (summary() for summary in hooks("summary")) if p is not None)
    return RunSummary(
        scenario=s.name,
        seed=s.seed,
        sim_time_s=float(data.time),
        wall_time_s=wall,
        realtime_factor=float(data.time) / wall if wall > 0 else math.inf,
        physics_steps=int(round(data.time / m.opt.timestep)),
        interrupted=interrupted,
        parts=parts,
    )


# ---------------------------------------------------------------------------------------------------
# Compiled (gyromj.compiled): one call a period


@warm_up_with(
    lambda: (np.zeros(4, dtype=np.int32)[::2], np.zeros(2, dtype=np.int32), np.zeros(1, dtype=np.int64), np.zeros(1))
)
@njit
def fatal_warning_since(counts: np.ndarray, seen: np.ndarray, fatal: np.ndarray, qvel: np.ndarray) -> int:
    """The first of the fatal MuJoCo warnings raised since seen (its index), -2 if the velocities are not
    finite, -1 if neither."""
    for w in fatal:
        if counts[w] > seen[w]:
            return w
    for v in qvel:
        if not math.isfinite(v):
            return -2
    return -1
