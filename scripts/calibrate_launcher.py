"""Calibrate the launcher's mounts against the paper's four angular-acceleration figures (Figs. 6-7).

Varies the stiffness and damping of the pedestal's and the turret's elements (each set of four equal),
in log space, by Nelder-Mead on the sum of squared log ratios of the four standard deviations of
``launcher-vibration`` to the paper's. Each evaluation runs a fast variant of the scenario: the gyro
platform's joints locked (its 10 kg payload and frames ride rigidly; they are 3 % of the launcher's
mass) and RK4 at 5e-4 s (no rotor nutation to resolve), on ``--seeds`` seeds in parallel. The result is
then to be checked on the full scene with ``gyromj run launcher-vibration``.

    python scripts/calibrate_launcher.py --evaluations 80 --seeds 2
    python scripts/calibrate_launcher.py --check pedestal.mount_stiffness=... (figures at one point)
    python scripts/calibrate_launcher.py --sensitivity      (each parameter +-20 % at the scenario's values)
"""

from __future__ import annotations

import argparse
import math
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from scipy.optimize import minimize

from gyromj.statistics import PAPER_LAUNCHER_SIGMA as PAPER

# The elements' stiffness and damping (each set of four equal), and where the turret's and pedestal's
# elements sit across the vehicle (their half-widths set the tilt stiffness apart from the pitch one).
PARAMETERS = (
    "pedestal.mount_stiffness",
    "pedestal.mount_damping",
    "turret.mount_stiffness",
    "turret.mount_damping",
    "pedestal.mount_half_width",
    "turret.mount_half_width",
)
FAST = ["sim.progress=false", "sim.timestep=0.0005"]


def figures_one(overrides: tuple[str, ...], seed: int) -> np.ndarray:
    from gyromj import scenario
    from gyromj.assembly import run
    from gyromj.model import build
    from gyromj.names import GYRO_GIMBALS, PLATFORM_JOINTS, SPIN_JOINTS

    s = scenario.load("launcher-vibration", [*FAST, f"seed={seed}", *overrides])
    scene = build(s, lock=(*PLATFORM_JOINTS, *GYRO_GIMBALS, *SPIN_JOINTS))
    summary = run(s, scene=scene).summary.to_dict()
    return np.array([summary[f"sigma_accel_{k}_rad_s2"] for k in PAPER])


def as_overrides(values: np.ndarray) -> tuple[str, ...]:
    return tuple(
        f"{key}={v:.6g}" if key.endswith("half_width") else f"{key}=[{v:.6g}, {v:.6g}, {v:.6g}, {v:.6g}]"
        for key, v in zip(PARAMETERS, values)
    )


class Evaluator:
    def __init__(self, seeds: int, pool: ProcessPoolExecutor, extra: tuple[str, ...]):
        self.seeds, self.pool, self.extra, self.count = seeds, pool, extra, 0

    def figures(self, overrides: tuple[str, ...]) -> np.ndarray:
        jobs = [self.pool.submit(figures_one, (*self.extra, *overrides), seed) for seed in range(self.seeds)]
        return np.mean([j.result() for j in jobs], axis=0)

    def cost(self, log_values: np.ndarray) -> float:
        values = np.exp(log_values)
        f = self.figures(as_overrides(values))
        ratio = f / np.array(list(PAPER.values()))
        cost = float(np.sum(np.log(ratio) ** 2))
        self.count += 1
        print(
            f"{self.count:3d} "
            + " ".join(f"{v:10.4g}" for v in values)
            + " | "
            + " ".join(f"{r:6.3f}" for r in ratio)
            + f" | cost {cost:.4f}",
            flush=True,
        )
        return cost


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--evaluations", type=int, default=80)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument(
        "--start", type=float, nargs=len(PARAMETERS), metavar="X", help="start: " + ", ".join(PARAMETERS)
    )
    parser.add_argument("--set", action="append", default=[], help="extra scenario override (repeatable)")
    parser.add_argument("--check", action="store_true", help="only print the figures at the scenario's values")
    parser.add_argument("--sensitivity", action="store_true", help="d log(figure) / d log(parameter), +-20 %")
    args = parser.parse_args()
    from gyromj import scenario

    s = scenario.load("launcher-vibration", args.set)
    p, t = s.pedestal, s.turret
    current = np.array([p.mount_stiffness[0], p.mount_damping[0], t.mount_stiffness[0], t.mount_damping[0],
                        p.mount_half_width, t.mount_half_width])  # fmt: skip
    start = np.array(args.start) if args.start else current
    print("parameters: " + ", ".join(PARAMETERS))
    print("paper:      " + ", ".join(f"{k} {v}" for k, v in PAPER.items()))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.seeds) as pool:
        ev = Evaluator(args.seeds, pool, tuple(args.set))
        if args.check:
            f = ev.figures(as_overrides(start))
            print(
                "figures:    " + ", ".join(f"{k} {v:.4g} ({v / PAPER[k]:.3f} of the paper's)" for k, v in zip(PAPER, f))
            )
        elif args.sensitivity:
            base = ev.figures(as_overrides(start))
            print("d log(figure) / d log(parameter), centred at +-20 %:")
            for i, key in enumerate(PARAMETERS):
                up, down = start.copy(), start.copy()
                up[i] *= 1.2
                down[i] /= 1.2
                fu, fd = ev.figures(as_overrides(up)), ev.figures(as_overrides(down))
                slope = np.log(fu / fd) / (2 * math.log(1.2))
                print(f"  {key:<26} " + ", ".join(f"{k} {v:+.2f}" for k, v in zip(PAPER, slope)))
            print("at " + ", ".join(f"{k} {v:.4g}" for k, v in zip(PAPER, base)))
        else:
            x0 = np.log(start)
            simplex = np.vstack([x0] + [x0 + 0.2 * np.eye(len(x0))[i] for i in range(len(x0))])  # +22 % steps
            options = {"maxfev": args.evaluations, "initial_simplex": simplex, "fatol": 1e-4}
            result = minimize(ev.cost, x0, method="Nelder-Mead", options=options)
            best = np.exp(result.x)
            print("best: " + ", ".join(f"{k} = {v:.4g}" for k, v in zip(PARAMETERS, best)) + f", cost {result.fun:.4f}")
    print(f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
