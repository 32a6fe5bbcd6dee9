"""``gyromj tune``: LQR weights "matched experimentally" (paper §5), by a search on simulated runs.

(A study, not a controller: it runs the scene; the weights it writes are read by controllers.feedback.)

The search starts at the paper's initial weights (5.7) and scales six groups of them (gyro angles,
gyro rates, platform angles, platform rates, platform motors, gyro torquers) by factors 10^p, p found by
Nelder-Mead (scipy). The cost of a candidate, summed over the training seeds:

    J = integral of t |e(t)| dt  +  100 * integral of sum_k max(0, |u_k| / u_max,k - 1) dt

the ITAE of the platform's inertial attitude error [rad s^2] plus a penalty on commands beyond the
motors' limits. A candidate whose sampled loop is unstable costs 1e6. The result is then run on a seed
the search did not see, next to the initial weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from gyromj.controllers.feedback import PlatformController, state_limits
from gyromj.controllers.lqr import DesignError, initial_weights
from gyromj.model import build
from gyromj.scenario import Scenario
from gyromj.study import run

GROUPS = ("gyro_angle", "gyro_rate", "platform_angle", "platform_rate", "platform_motor", "gyro_torquer")
PENALTY = 100.0
UNSTABLE_COST = 1e6


def _masks() -> tuple[list[np.ndarray], list[np.ndarray]]:
    from gyromj.controllers.linearize import SUBSYSTEM_JOINTS

    gyro = np.array([j.startswith("gyro") for j in SUBSYSTEM_JOINTS])
    q_masks = [
        np.concatenate([gyro, np.zeros(7, bool)]),
        np.concatenate([np.zeros(7, bool), gyro]),
        np.concatenate([~gyro, np.zeros(7, bool)]),
        np.concatenate([np.zeros(7, bool), ~gyro]),
    ]
    motor = np.array([True] * 3 + [False] * 4)
    return q_masks, [motor, ~motor]


class _BudgetSpent(Exception):
    """The search has used its evaluations."""


def scaled_weights(q0: np.ndarray, r0: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Q, R with each group of the diagonals scaled by 10^p (p: 6 exponents, GROUPS order)."""
    q_masks, r_masks = _masks()
    q, r = np.diag(q0).copy(), np.diag(r0).copy()
    for mask, exponent in zip(q_masks, p[:4]):
        q[mask] *= 10.0**exponent
    for mask, exponent in zip(r_masks, p[4:]):
        r[mask] *= 10.0**exponent
    return np.diag(q), np.diag(r)


@dataclass
class Trial:
    cost: float
    itae: float
    excess: float
    settling_time_s: float | None  # None: not settled, or no initial displacement to settle from


@dataclass
class TuneResult:
    q: np.ndarray
    r: np.ndarray
    exponents: np.ndarray
    initial: Trial
    final: Trial
    holdout_seed: int
    holdout_initial: Trial
    holdout_final: Trial
    evaluations: int
    history: list[float] = field(default_factory=list)


def evaluate(scenario: Scenario, q: np.ndarray, r: np.ndarray, seed: int) -> Trial:
    """The cost of weights (Q, R) on one simulated run of the scenario with that seed."""
    s = scenario.model_copy(update={"seed": seed})
    scene = build(s)
    try:
        controller = PlatformController(scene, weights=(q, r))
    except DesignError:
        return Trial(UNSTABLE_COST, math.inf, math.inf, math.inf)
    run(s, scene=scene, controller=controller)
    figures = controller.summary()
    cost = controller.itae + PENALTY * controller.excess
    return Trial(cost, controller.itae, controller.excess, figures.settling_time_s)


def tune(
    scenario: Scenario,
    seeds: tuple[int, ...] = (0,),
    holdout_seed: int | None = None,
    max_evaluations: int = 60,
    progress=print,
    executor=None,
) -> TuneResult:
    """Search the weights of the scenario's controller; see the module's docstring for the cost.

    executor: where the runs go (gyromj.executor; the seeds of one candidate run in parallel); None runs
    them here, one after another."""
    scene = build(scenario)
    x_max, u_max = state_limits(scene)
    q0, r0 = initial_weights(x_max, u_max)
    history: list[float] = []

    def trials(q: np.ndarray, r: np.ndarray, on: tuple[int, ...]) -> list[Trial]:
        if executor is None:
            return [evaluate(scenario, q, r, seed) for seed in on]
        futures = [executor.submit(evaluate, scenario, q, r, seed) for seed in on]
        return [f.result() for f in futures]

    best_seen = {"cost": math.inf, "p": np.zeros(len(GROUPS))}

    seen: dict[tuple, float] = {}

    def cost(p: np.ndarray) -> float:
        key = tuple(np.round(p, 12))
        if key in seen:  # Nelder-Mead asks for its start again: not a new evaluation
            return seen[key]
        if len(history) >= max_evaluations:  # the budget counts every evaluation, the start's included
            raise _BudgetSpent
        q, r = scaled_weights(q0, r0, p)
        total = sum(t.cost for t in trials(q, r, seeds))
        history.append(total)
        seen[key] = total
        if total < best_seen["cost"]:
            best_seen.update(cost=total, p=np.array(p, dtype=float))
        progress(f"  evaluation {len(history):3d}: cost {total:.6g}  exponents {np.round(p, 3).tolist()}")
        return total

    start = np.zeros(len(GROUPS))
    cost(start)
    try:
        minimize(
            cost,
            start,
            method="Nelder-Mead",
            options={"initial_simplex": np.vstack([start, np.eye(len(GROUPS))]), "xatol": 0.02},
        )
    except _BudgetSpent:
        pass
    best = best_seen["p"]
    q, r = scaled_weights(q0, r0, best)
    holdout = holdout_seed if holdout_seed is not None else max(seeds) + 1
    initial, holdout_initial = trials(q0, r0, (seeds[0], holdout))
    final, holdout_final = trials(q, r, (seeds[0], holdout))
    return TuneResult(
        q=q,
        r=r,
        exponents=best,
        initial=initial,
        final=final,
        holdout_seed=holdout,
        holdout_initial=holdout_initial,
        holdout_final=holdout_final,
        evaluations=len(history),
        history=history,
    )


def write_weights(result: TuneResult, path: Path, scenario: Scenario, note: str = "", force: bool = False) -> None:
    """A weights file that scenarios name with control.weights (q: 14 diagonal entries, r: 7)."""
    lines = [
        f"# LQR weights found by `gyromj tune {scenario.name}` ({result.evaluations} evaluations).",
        f"# cost (ITAE + {PENALTY:g} x limit excess): initial {result.initial.cost:.6g}, "
        f"final {result.final.cost:.6g};",
        f"# on the unseen seed {result.holdout_seed}: initial {result.holdout_initial.cost:.6g}, "
        f"final {result.holdout_final.cost:.6g}",
        f"# group exponents (10^p on the rule-5.7 weights, {', '.join(GROUPS)}):",
        f"#   {np.round(result.exponents, 4).tolist()}",
    ]
    if note:
        lines.append(f"# {note}")
    lines.append("q = [" + ", ".join(f"{v:.9g}" for v in np.diag(result.q)) + "]")
    lines.append("r = [" + ", ".join(f"{v:.9g}" for v in np.diag(result.r)) + "]")
    from gyromj.outputs import write_text

    write_text(path, "\n".join(lines) + "\n", force)


__all__ = ["tune", "evaluate", "write_weights", "scaled_weights", "GROUPS"]
