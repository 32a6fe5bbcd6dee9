"""The mutation check of the control period: does a wrong sign, division, index, dropped term, delay or gain
fail a test?

Each mutant is one small edit to the control period's arithmetic (gyromj/controllers/period.py, the platform
controller in gyromj/controllers/feedback.py, the Kalman filter). For each, the repository's working tree is
copied to a temporary folder, the edit applied there (the checkout is never touched), and the physics tests
of the control period run against the copy (``PYTHONPATH`` puts it first; its own numba cache folder), stopping
at the first failure. A mutant no test fails is a survivor: the check prints it and exits 1.

    .venv/bin/python scripts/mutation_check.py             # every mutant (about 10 minutes on 2 cores)
    .venv/bin/python scripts/mutation_check.py --list      # the mutants, one a line
    .venv/bin/python scripts/mutation_check.py --only 3,17 # some of them

Add a mutant when you add arithmetic to the period; a survivor means a test to write, not a mutant to drop.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

REPO = Path(__file__).resolve().parents[1]
PERIOD = "gyromj/controllers/period.py"
FEEDBACK = "gyromj/controllers/feedback.py"
ESTIMATOR = "gyromj/controllers/estimator.py"
# The tests that hold the control period to its laws (fast ones first: a mutant stops at its first failure).
TESTS = [
    "tests/test_period.py",
    "tests/test_control.py",
    "tests/test_estimator.py",
    "tests/test_lqr.py",
    "tests/test_kernels.py",
]


class Mutant(NamedTuple):
    path: str
    before: str
    after: str
    what: str


MUTANTS = [
    Mutant(PERIOD, "across / math.cos(pitch)", "across * math.cos(pitch)", "yaw rate: / cos -> * cos"),
    Mutant(PERIOD, "c * wy - s * wz", "c * wy + s * wz", "pitch rate: a sign"),
    Mutant(PERIOD, "wx + across * math.tan(pitch)", "wx - across * math.tan(pitch)", "roll rate: a sign"),
    Mutant(PERIOD, "across = s * wy + c * wz", "across = c * wy + s * wz", "Euler rates: sin and cos swapped"),
    Mutant(
        PERIOD,
        "w, x, y, z = q[0], -q[1], -q[2], -q[3]",
        "w, x, y, z = q[0], q[1], q[2], q[3]",
        "base rotation: by q instead of its inverse",
    ),  # fmt: skip
    Mutant(
        PERIOD,
        "x[layout.platform_x[k]] = attitude[axis]",
        "x[layout.platform_x[k]] = -attitude[axis]",
        "platform attitude: a sign",
    ),  # fmt: skip
    Mutant(
        PERIOD,
        "x[layout.gimbal_x[i]] = sd[layout.gimbal_sensors[i]]",
        "x[layout.gimbal_x[i]] = sd[layout.gimbal_sensors[i] + 1]",
        "gimbal sensors: an address off by one",
    ),  # fmt: skip
    Mutant(PERIOD, "x[i] += design.angle_bias", "x[i] -= design.angle_bias", "angle bias: a sign"),
    Mutant(
        PERIOD,
        "        for i in range(RATE):\n            x[i] += noise[i]",
        "        for i in range(RATE):\n            x[i] += noise[i + RATE]",
        "angle noise: the rates' row",
    ),  # fmt: skip
    Mutant(
        PERIOD,
        "added = x[layout.platform_x[k]] - attitude[layout.platform_axis[k]]",
        "added = x[layout.platform_x[k]]",
        "estimation error: the truth not subtracted",
    ),  # fmt: skip
    Mutant(
        PERIOD,
        "(pickoffs[i] - last_pickoffs[i]) / design.dt",
        "(pickoffs[i] - last_pickoffs[i]) * design.dt",
        "pick-off rates: / dt -> * dt",
    ),  # fmt: skip
    Mutant(
        PERIOD,
        "x_p[RATE + layout.platform_x[k]] = reference[1, axis]",
        "x_p[RATE + layout.platform_x[k]] = reference[2, axis]",
        "reference state: acceleration for rate",
    ),  # fmt: skip
    Mutant(
        PERIOD,
        "reference[2, axis] - base_acc[axis]",
        "reference[2, axis] + base_acc[axis]",
        "feedforward: the base acceleration's sign",
    ),  # fmt: skip
    Mutant(
        PERIOD,
        "reference[1, axis] - base_rate[axis]",
        "reference[1, axis] + base_rate[axis]",
        "feedforward: the base rate's sign",
    ),  # fmt: skip
    Mutant(
        PERIOD, "= reference[0, axis] - base_angle[axis]", "= reference[0, axis]", "feedforward: the base angle dropped"
    ),  # fmt: skip
    Mutant(
        PERIOD,
        "ff.qvel[layout.motor_dofs[k]] / design.friction_velocity",
        "ff.qvel[layout.motor_dofs[k]] * design.friction_velocity",
        "friction feedforward: / v_s -> * v_s",
    ),  # fmt: skip
    Mutant(PERIOD, "error[i] = x[i] - x_p[i]", "error[i] = x_p[i] - x[i]", "u_k = -K x*: the error's sign"),
    Mutant(
        PERIOD,
        "u_p[k] + design.friction[k] * work.friction_tanh[k]",
        "u_p[k] - design.friction[k] * work.friction_tanh[k]",
        "friction feedforward: a sign",
    ),  # fmt: skip
    Mutant(
        PERIOD,
        "ctrl[layout.motor_ids[k]] = u_p[k] + u_k[k]",
        "ctrl[layout.motor_ids[k]] = u_p[k] - u_k[k]",
        "u = u_p + u_k: a sign",
    ),  # fmt: skip
    Mutant(PERIOD, "figures[ITAE] += t * norm * dt", "figures[ITAE] += norm * dt", "ITAE: the t dropped"),
    Mutant(
        PERIOD,
        "largest > 0.02 * figures[INITIAL_ERROR]",
        "largest > 0.2 * figures[INITIAL_ERROR]",
        "settling: 20 % for 2 %",
    ),  # fmt: skip
    Mutant(
        PERIOD,
        "max(magnitude / design.limits[k] - 1.0, 0.0)",
        "max(magnitude / design.limits[k], 0.0)",
        "excess: the limit not subtracted",
    ),  # fmt: skip
    Mutant(
        FEEDBACK, "        ff.qvel[self.spin_dofs] = self.spin_rates\n", "", "free base: the rotors' momentum dropped"
    ),  # fmt: skip
    Mutant(
        FEEDBACK,
        "self.delay_periods = round(s.sensors.delay / self.ctrl_dt)",
        "self.delay_periods = round(s.sensors.delay / self.ctrl_dt) + 1",
        "the sensors' delay: off by one",
    ),  # fmt: skip
    Mutant(
        FEEDBACK,
        "self.last_correction = self.work.u_k.copy()",
        "self.last_correction = 2 * self.work.u_k",
        "the filter's input: a gain in the estimator's path only",
    ),  # fmt: skip
    Mutant(
        FEEDBACK,
        "minus_K=np.ascontiguousarray(-gains.K)",
        "minus_K=np.ascontiguousarray(gains.K)",
        "the LQR gain's sign",
    ),  # fmt: skip
    Mutant(
        FEEDBACK,
        "ff.qacc[v : v + 3] = self.linear_acc + self.gravity",
        "ff.qacc[v : v + 3] = self.linear_acc - self.gravity",
        "free base: gravity's sign",
    ),  # fmt: skip
    Mutant(
        FEEDBACK,
        "period.reference_state(self.reference(max(t, 0.0), np.zeros((3, 3))), self.layout, x_p)",
        "period.reference_state(self.reference(t + 0.01, np.zeros((3, 3))), self.layout, x_p)",
        "the filter's reference: 10 ms late",
    ),  # fmt: skip
    Mutant(
        ESTIMATOR,
        "self.x = self.x + f.M @ (y - f.C @ self.x)",
        "self.x = self.x - f.M @ (y - f.C @ self.x)",
        "Kalman update: the innovation's sign",
    ),  # fmt: skip
]


def copy_tree(target: Path) -> None:
    """The working tree as it is (tracked and untracked files, not what git ignores) into target."""
    files = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=REPO, capture_output=True, check=True, text=True,
    ).stdout.split("\0")  # fmt: skip
    for name in filter(None, files):
        source = REPO / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)


def run_mutant(mutant: Mutant, tests: list[str]) -> tuple[bool, float, str]:
    """(killed, seconds, the first failing test's line) for one mutant."""
    with tempfile.TemporaryDirectory(prefix="gyromj-mutant-") as tmp:
        root = Path(tmp) / "repo"
        copy_tree(root)
        path = root / mutant.path
        text = path.read_text(encoding="utf-8")
        if text.count(mutant.before) != 1:
            raise SystemExit(f"mutation_check: {mutant.what!r}: {mutant.before!r} occurs {text.count(mutant.before)}x "
                             f"in {mutant.path}, not once (the code moved: update the mutant)")  # fmt: skip
        path.write_text(text.replace(mutant.before, mutant.after), encoding="utf-8")
        env = {**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": str(Path(tmp) / "numba")}
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
            cwd=root, env=env, capture_output=True, text=True,
        )  # fmt: skip
        seconds = time.perf_counter() - start
    failed = [line for line in done.stdout.splitlines() if line.startswith("FAILED") or line.startswith("ERROR")]
    return done.returncode != 0, seconds, failed[0] if failed else done.stdout.strip().splitlines()[-1:]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--list", action="store_true", help="print the mutants and exit")
    parser.add_argument("--only", help="comma-separated mutant numbers (from --list) to run")
    args = parser.parse_args()
    chosen = list(enumerate(MUTANTS, 1))
    if args.list:
        for n, m in chosen:
            print(f"{n:3d}  {m.path}: {m.what}")
        return 0
    if args.only:
        try:
            wanted = {int(v) for v in args.only.split(",")}
        except ValueError:
            parser.error(f"--only: comma-separated numbers, got {args.only!r}")
        if not wanted <= set(range(1, len(MUTANTS) + 1)):
            parser.error(f"--only: numbers from 1 to {len(MUTANTS)}, got {args.only!r}")
        chosen = [(n, m) for n, m in chosen if n in wanted]
    survivors = []
    for n, mutant in chosen:
        killed, seconds, by = run_mutant(mutant, TESTS)
        print(f"{n:3d}  {'killed  ' if killed else 'SURVIVED'}  {seconds:5.1f} s  {mutant.what}  <- {by}", flush=True)
        if not killed:
            survivors.append(n)
    print(f"{len(chosen) - len(survivors)} of {len(chosen)} mutants killed; survivors: {survivors or 'none'}")
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
