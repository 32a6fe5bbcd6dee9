"""``gyromj calibrate [SCENARIO]``: the launcher's four figures (paper Figs. 6-7) from its spectra.

Prints the spectral estimate (gyromj.spectral) of the standard deviations of the pedestal's and turret's
angular accelerations in pitch and tilt for the scenario's parameters, beside the paper's, and the time
it took (about a second: the figure a calibration can afford to evaluate many times). ``--summary-json F``
writes them; ``--figure F.png`` draws the four acceleration PSDs with their dominant frequencies.

``--fit --out FILE.toml`` calibrates the launcher's unpublished parameters (:data:`PARAMETERS`: masses,
inertias, centre-of-mass heights, element positions, stiffness and damping of each body's elements, and
the vehicle's roll inertia, unsprung masses, suspension damping and tyres), each inside the plausibility
bound argued in docs/sources.md §4, by differential evolution (``scipy.optimize.differential_evolution``)
on the spectral model, its best point polished by L-BFGS-B. The objective is the sum of the squared log
ratios of the four figures to the paper's, plus ``--prior-weight`` times the squared distance from the
scenario's own values (each parameter's move a fraction of its bound's range): of the many points that
reach four figures, the one nearest the first estimates. It writes the scenario with the parameters it
found (``gyromj run FILE.toml`` runs it), reports each parameter against its bound and, for each bound the
point meets, what relaxing it alone would give (whether it binds). Damping is searched as the damping
ratio of each body's heave on its elements, zeta = c / sqrt(k m) per element (m the mass it carries).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shlex
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gyromj.statistics import PAPER_LAUNCHER_SIGMA as PAPER

LABELS = {
    "pedestal_pitch": "pedestal pitch",
    "pedestal_tilt": "pedestal tilt",
    "turret_pitch": "turret pitch",
    "turret_tilt": "turret tilt",
}


@dataclass(frozen=True)
class Bound:
    """One calibrated parameter: its scenario key, its plausibility bound and whether it is searched in
    log space. ``key`` may be a pseudo-key: ``<body>.mount_damping_ratio`` (zeta, converted to the
    elements' c) or ``turret.platform_inertia_scale`` (all three of the platform's principal inertias)."""

    key: str
    low: float
    high: float
    log: bool = False


# The turret platform's principal inertias as first estimated (docs/sources.md §4), which
# platform_inertia_scale multiplies: its bound is 0.5-2 times these, whatever the parameter set holds.
PLATFORM_INERTIA = (60.0, 70.0, 95.0)
# The bounds' arguments are in docs/sources.md §4 ("Calibration bounds").
PARAMETERS = (
    Bound("pedestal.mass", 250.0, 800.0, log=True),
    Bound("pedestal.tilt_inertia", 20.0, 150.0, log=True),
    Bound("pedestal.pitch_inertia", 25.0, 180.0, log=True),
    Bound("pedestal.com_height", 0.15, 0.6),
    Bound("pedestal.mount_half_length", 0.4, 0.8),
    Bound("pedestal.mount_half_width", 0.35, 0.75),
    Bound("pedestal.mount_stiffness", 1e5, 5e6, log=True),
    Bound("pedestal.mount_damping_ratio", 0.01, 0.2, log=True),
    Bound("turret.platform_mass", 200.0, 500.0, log=True),
    Bound("turret.rail_guide_mass", 150.0, 400.0, log=True),
    Bound("turret.platform_inertia_scale", 0.5, 2.0, log=True),
    Bound("turret.platform_com_height", 0.05, 0.4),
    Bound("turret.rail_pivot_height", 0.2, 0.8),
    Bound("turret.mount_half_length", 0.3, 0.7),
    Bound("turret.mount_half_width", 0.2, 0.6),
    Bound("turret.mount_stiffness", 1e5, 5e6, log=True),
    Bound("turret.mount_damping_ratio", 0.01, 0.2, log=True),
    Bound("vehicle.roll_inertia", 3000.0, 9000.0, log=True),
    Bound("vehicle.unsprung_mass", 200.0, 450.0, log=True),
    Bound("vehicle.suspension_damping", 1e4, 3e4, log=True),
    Bound("vehicle.tyre_stiffness", 5e5, 1.5e6, log=True),
    Bound("vehicle.tyre_damping", 0.0, 2000.0),
)


BOUNDS = {b.key: b for b in PARAMETERS}


# The two searched quantities that are not fields, and the fields that set them.
SET_BY = {
    "mount_damping_ratio": "; c/sqrt(k m), set by {body}.mount_damping and {body}.mount_stiffness",
    "platform_inertia_scale": "; of the first (60, 70, 95) kg m^2, set by turret.platform_inertia",
}


def carried_masses(s) -> dict[str, float]:
    """The mass each body's elements carry [kg] (the compiled model's subtree masses)."""
    from gyromj.model import build

    m = build(s).model
    return {body: float(m.body_subtreemass[m.body(body).id]) for body in ("pedestal", "turret")}


def element_values(s, carried: dict[str, float]) -> dict[str, list[float]]:
    """Each PARAMETERS key's values in scenario s, one per element where the parameter has one (each
    element's damping ratio c_i / sqrt(k_i m)), else one."""
    flat = s.flat()
    out = {}
    for b in PARAMETERS:
        body, name = b.key.split(".")
        if name == "mount_damping_ratio":
            k, c = flat[f"{body}.mount_stiffness"], flat[f"{body}.mount_damping"]
            out[b.key] = [float(ci / math.sqrt(ki * carried[body])) for ki, ci in zip(k, c)]
        elif name == "platform_inertia_scale":
            out[b.key] = [float(i / e) for i, e in zip(flat["turret.platform_inertia"], PLATFORM_INERTIA)]
        else:
            value = flat[b.key]
            out[b.key] = [float(v) for v in value] if isinstance(value, list) else [float(value)]
    return out


def current_values(s, carried: dict[str, float]) -> dict[str, float]:
    """Each PARAMETERS key's value in scenario s, the mean over the elements where there are four."""
    return {key: float(np.mean(values)) for key, values in element_values(s, carried).items()}


def outside_bounds(s, carried: dict[str, float]) -> list[str]:
    """The PARAMETERS keys of which any value (any element's) lies outside its bound."""
    values = element_values(s, carried)
    return [b.key for b in PARAMETERS if not all(b.low <= v <= b.high for v in values[b.key])]


def unit(key: str) -> str:
    """The unit of a PARAMETERS key (the parameter set's; "-" for a ratio or a scale)."""
    from gyromj.scenario import field_info

    if key.endswith(("_ratio", "_scale")):
        return "-"
    return field_info(key).json_schema_extra["unit"]


# Significant digits of a fitted value as written: the search's own resolution is coarser (its tolerance
# and the model's 15 % bounds), and more digits are only the round-off of products (0.30000000000000004)
FIT_DIGITS = 6


def _short(value: float) -> str:
    """A fitted value as TOML and --set write it: FIT_DIGITS significant digits, no trailing round-off."""
    return repr(float(f"{value:.{FIT_DIGITS}g}"))


def overrides(values: dict[str, float], base, carried: dict[str, float]) -> list[str]:
    """--set overrides that give scenario ``base`` these PARAMETERS values. The carried masses move with
    the candidate's masses (linearly: a subtree mass is a sum)."""
    t = base.turret
    turret_change = (
        values["turret.platform_mass"] + values["turret.rail_guide_mass"] - t.platform_mass - t.rail_guide_mass
    )
    carried = {
        "pedestal": carried["pedestal"] + values["pedestal.mass"] - base.pedestal.mass + turret_change,
        "turret": carried["turret"] + turret_change,
    }
    out = []
    for b in PARAMETERS:
        body, name = b.key.split(".")
        v = float(values[b.key])
        if name == "mount_damping_ratio":
            c = _short(v * math.sqrt(values[f"{body}.mount_stiffness"] * carried[body]))
            out.append(f"{body}.mount_damping=[{c}, {c}, {c}, {c}]")
        elif name == "mount_stiffness":
            out.append(f"{b.key}=[{_short(v)}, {_short(v)}, {_short(v)}, {_short(v)}]")
        elif name == "platform_inertia_scale":
            out.append(f"turret.platform_inertia=[{', '.join(_short(v * i) for i in PLATFORM_INERTIA)}]")
        else:
            out.append(f"{b.key}={_short(v)}")
    return out


def _to_values(x: np.ndarray) -> dict[str, float]:
    def value(b: Bound, v: float) -> float:
        v = float(math.exp(v) if b.log else v)
        for end in (b.low, b.high):  # exp(log(end)) may miss the end by a unit in the last place
            if abs(v - end) <= 1e-12 * abs(end):
                return end
        return v

    return {b.key: value(b, v) for b, v in zip(PARAMETERS, x)}


def _clip(b: Bound, value: float) -> float:
    return min(max(value, b.low), b.high)


def _to_search(values: dict[str, float]) -> np.ndarray:
    """The search's coordinates of PARAMETERS values, each clipped into its bound."""
    return np.array([(math.log if b.log else float)(_clip(b, values[b.key])) for b in PARAMETERS])


def search_bounds() -> list[tuple[float, float]]:
    """Each parameter's bound in the search's own scale (log where the parameter is searched in log)."""
    return [(math.log(b.low), math.log(b.high)) if b.log else (b.low, b.high) for b in PARAMETERS]


# The objective of a point MuJoCo refuses to compile: far above any reachable one (four log ratios of 10x
# give 21), so the search leaves it.
INFEASIBLE = 100.0


def mismatch(sigma: dict[str, float] | None) -> float:
    """sum over the four figures of log^2(spectral / paper); INFEASIBLE where there is no point."""
    return INFEASIBLE if sigma is None else float(sum(math.log(sigma[k] / PAPER[k]) ** 2 for k in PAPER))


class Objective:
    """The calibration's objective at a point of the search (picklable): the figures' mismatch plus
    ``prior_weight`` times the squared distance from the scenario's own values, each parameter's move
    measured as a fraction of its bound's range (in the search's scale). Four figures cannot fix 22
    parameters; the distance picks, of the points that reach the figures, the one that changes the
    first estimates least."""

    def __init__(self, scenario: str, overrides_given: list[str], prior_weight: float = 0.0):
        from gyromj.scenario import load

        self.scenario, self.given, self.prior_weight = scenario, overrides_given, prior_weight
        self.base = load(scenario, overrides_given)
        self.carried = carried_masses(self.base)
        self.prior = _to_search(current_values(self.base, self.carried))
        self.span = np.array([high - low for low, high in search_bounds()])

    def sigma(self, x: np.ndarray) -> dict[str, float] | None:
        """The four spectral figures at point x [rad/s^2]; None where no rigid body has its inertias."""
        from gyromj.errors import ImpossibleInertia
        from gyromj.scenario import load
        from gyromj.spectral import launcher_spectra

        s = load(self.scenario, [*self.given, *overrides(_to_values(x), self.base, self.carried)])
        try:
            return dict(launcher_spectra(s).sigma)
        except ImpossibleInertia:  # a body no rigid body can be (its principal inertias' triangle inequality)
            return None

    def distance(self, x: np.ndarray) -> float:
        """The squared distance from the scenario's values, in fractions of each bound's range."""
        return float(np.sum(((np.asarray(x) - self.prior) / self.span) ** 2))

    def of(self, x: np.ndarray, sigma: dict[str, float] | None) -> float:
        return mismatch(sigma) + self.prior_weight * self.distance(x)

    def __call__(self, x: np.ndarray) -> float:
        return self.of(x, self.sigma(x))


def fit(scenario: str, given: list[str], generations: int, popsize: int, workers: int, seed: int,
        prior_weight: float = 0.0, polish: bool = True):  # fmt: skip
    """The calibration: (values found, objective, evaluations, the objective function). The search starts
    from a population that holds the scenario's own values (clipped into their bounds); with ``polish``
    a bounded quasi-Newton search (L-BFGS-B, its gradient by forward differences evaluated in parallel)
    descends from its best and from the scenario's values, and the better end is kept, so that a bound
    that binds is met, not approached."""
    from scipy.optimize import differential_evolution, minimize

    from gyromj.executor import LocalExecutor
    from gyromj.progress import eta_text

    objective = Objective(scenario, given, prior_weight)
    bounds = np.array(search_bounds())
    started, generation = time.perf_counter(), 0

    def progress(intermediate_result) -> None:  # one line a generation: a search takes minutes
        nonlocal generation
        generation += 1
        elapsed = time.perf_counter() - started
        print(f"  generation {generation}/{generations}: best objective {intermediate_result.fun:.4g} "
              f"({elapsed:.0f} s{eta_text(elapsed, generation, generations)})", flush=True)  # fmt: skip

    # one supervised pool for the search and the polish: its workers die with this process and ignore
    # Ctrl-C (the parent's to handle), so an interruption prints no worker's traceback
    with LocalExecutor(workers) as pool:
        result = differential_evolution(
            objective, bounds, maxiter=generations, popsize=popsize, seed=seed,
            workers=pool.map if workers > 1 else 1, updating="deferred" if workers > 1 else "immediate",
            polish=False, tol=1e-8, x0=objective.prior, callback=progress,
        )  # fmt: skip
        x, cost, evaluations = result.x, float(result.fun), int(result.nfev)
        if polish:

            def with_gradient(x0: np.ndarray) -> tuple[float, np.ndarray]:
                # forward differences, a step of POLISH_STEP of each bound's range (inward at the upper
                # bound), the point and its n neighbours evaluated in parallel
                steps = POLISH_STEP * objective.span * np.where(x0 + POLISH_STEP * objective.span > bounds[:, 1], -1, 1)
                points = [x0, *(x0 + np.eye(len(x0))[i] * steps[i] for i in range(len(x0)))]
                values = list(pool.map(objective, points))
                return values[0], (np.array(values[1:]) - values[0]) / steps

            # from the search's best and from the scenario's own values: a 22-parameter search of a few
            # generations may end in another basin than the one the first estimates lie in
            for where, start in (("the search's best", result.x), ("the scenario's values", objective.prior)):
                print(f"  polishing from {where} (L-BFGS-B, at most {POLISH_ITERATIONS} iterations)", flush=True)
                found = minimize(with_gradient, start, jac=True, method="L-BFGS-B", bounds=bounds,
                                 options={"maxiter": POLISH_ITERATIONS})  # fmt: skip
                evaluations += int(found.nfev) * (len(x) + 1)
                if found.fun < cost:
                    x, cost = found.x, float(found.fun)
    return _to_values(x), cost, evaluations, objective


# The polish's finite-difference step, a fraction of each bound's range in the search's scale: far above
# the spectral model's round-off (its static equilibrium converges to 1e-9), far below the figures' scale.
POLISH_STEP = 1e-4
# The polish's budget of L-BFGS-B iterations (measured from the bundled values: the objective within 0.2 % of
# its end after 30, still creeping by 1e-4 an iteration after 40).
POLISH_ITERATIONS = 100


# The distance's weight: a parameter moved by its bound's whole range costs as much as one figure 3 % off
# (log^2 1.032 = 0.001), so the fit reaches the figures first and then stays near the first estimates.
# (Measured: at 0.01 the fit left the tilts 1.136 and 0.877 of the paper's, to stay 2.2 ranges² nearer.)
PRIOR_WEIGHT = 1e-3

# Beyond this the distance outweighs the figures: a parameter's whole-range move would cost as much as a
# figure off by a factor e, and the search would stay where it starts.
MAX_PRIOR_WEIGHT = 1.0

# How far past a bound the binding analysis looks: a tenth of the bound's range, in the search's scale.
RELAX = 0.1


def binding(objective: Objective, values: dict[str, float], at_bound: dict[str, str | None]) -> dict[str, dict]:
    """For each parameter the fit left at a bound: the objective and the four figures (ratios to the
    paper's) with that one parameter moved RELAX of its range past the bound, the others held. An
    objective that falls there means the bound binds: the paper's figures lie beyond it. A bound of 0 on
    a quantity that cannot be negative is a physical limit, not looked past (its entries None)."""
    x = _to_search(values)
    base = objective(x)
    out = {}
    for i, (b, (low, high)) in enumerate(zip(PARAMETERS, search_bounds())):
        side = at_bound.get(b.key)
        if side is None:
            continue
        moved = x.copy()
        moved[i] = (low - RELAX * (high - low)) if side == "low" else (high + RELAX * (high - low))
        if not b.log and b.low >= 0 and moved[i] < 0:  # a quantity that cannot be negative: not looked past
            out[b.key] = {"side": side, "relaxed_value": None, "objective": None, "objective_change": None,
                          "ratios": None}  # fmt: skip
            continue
        sigma = objective.sigma(moved)
        cost = objective.of(moved, sigma)
        out[b.key] = {
            "side": side,
            "relaxed_value": float(math.exp(moved[i]) if b.log else moved[i]),
            "objective": cost,
            "objective_change": cost - base,
            "ratios": None if sigma is None else {k: sigma[k] / PAPER[k] for k in PAPER},
        }
    return out


def summary(spectra, seconds: float, outside: list[str]) -> dict:
    """The command's figures under stable keys (docs/summary.md)."""
    out: dict = {f"spectral_sigma_accel_{k}_rad_s2": v for k, v in spectra.sigma.items()}
    out["spectral_dominant_frequency_hz"] = spectra.dominant_hz()
    out["spectral_missiles_aboard_weights"] = {str(k): v for k, v in sorted(spectra.weights.items())}
    out["paper_sigma_accel_rad_s2"] = dict(PAPER)
    out["wall_time_s"] = seconds
    out["parameters_outside_bounds"] = outside  # PARAMETERS keys outside their bound (docs/sources.md §4)
    return out


def figure(spectra, title: str, path: Path) -> None:
    """The four acceleration PSDs (as the run measures them), each with its dominant frequency."""
    from gyromj.figures import subplots

    fig, axes = subplots(2, 2, figsize=(10, 6.5), sharex=True, layout="constrained")
    dominant = spectra.dominant_hz()
    for ax, (i, key) in zip(axes.flat, enumerate(PAPER)):
        ax.semilogy(spectra.frequency_hz, spectra.psd[:, i], lw=0.8)
        ax.axvline(dominant[key], color="tab:red", lw=0.8, ls=":")
        ax.set_title(
            f"{LABELS[key]}: σ {spectra.sigma[key]:.2f} rad/s² (paper {PAPER[key]:.2f}), peak {dominant[key]:.2f} Hz",
            fontsize=9,
        )
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylim(bottom=max(spectra.psd[:, i].max() * 1e-5, 1e-12))
    for ax in axes[1]:
        ax.set_xlabel("frequency [Hz]")
    for ax in axes[:, 0]:
        ax.set_ylabel("PSD [(rad/s²)²/Hz]")
    fig.suptitle(f"{title}: launcher angular accelerations (body axes), spectral model")
    fig.savefig(path, dpi=110, format="png")


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string is a JSON string
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def scenario_toml(scenario: str, given: list[str], header: str, name: str) -> str:
    """The scenario file ``scenario`` under a new name with the overrides ``given`` written into it (its
    tables one level deep, as every scenario file is)."""
    from gyromj.scenario import _set_dotted, parse_override, read_toml, resolve_path

    raw = read_toml(resolve_path(scenario), "scenario file")
    raw["name"] = name
    for item in given:
        _set_dotted(raw, *parse_override(item))
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [f"{k} = {_toml_value(v)}" for k, v in raw.items() if not isinstance(v, dict)]
    for table, entries in raw.items():
        if isinstance(entries, dict):
            lines += ["", f"[{table}]", *(f"{k} = {_toml_value(v)}" for k, v in entries.items())]
    return "\n".join(lines) + "\n"


def _print_figures(spectra, seconds: float, title: str) -> None:
    dominant = spectra.dominant_hz()
    print(f"{title}: launcher angular accelerations from the spectral model (rad/s², body axes)")
    print(f"  {'figure':<16} {'paper':>9} {'spectral':>9} {'ratio':>7} {'peak Hz':>8}")
    for key, value in spectra.sigma.items():
        print(f"  {LABELS[key]:<16} {PAPER[key]:9.3f} {value:9.3f} {value / PAPER[key]:7.3f} {dominant[key]:8.2f}")
    aboard = ", ".join(f"{k}: {w:.0%}" for k, w in sorted(spectra.weights.items(), reverse=True))
    print(f"  missiles aboard over the statistics' window: {aboard}")
    print(f"  computed in {seconds:.2f} s")


def parameter_table(values: dict[str, float]) -> tuple[list[str], dict[str, dict]]:
    """Each calibrated parameter against its bound: printed lines and their JSON (``at_bound``: within
    1 % of the range, in the search's own scale, of an end)."""
    lines, table = [f"  {'parameter':<34} {'value':>11} {'bound':>21} {'unit':>7}  position"], {}
    for b in PARAMETERS:
        v = values[b.key]
        scale = math.log if b.log else float
        position = (scale(v) - scale(b.low)) / (scale(b.high) - scale(b.low)) if b.low <= v <= b.high else None
        at = None if position is None else "low" if position < 0.01 else "high" if position > 0.99 else None
        table[b.key] = {"value": v, "low": b.low, "high": b.high, "unit": unit(b.key), "at_bound": at}
        where = "OUTSIDE" if position is None else f"{100 * position:5.1f} %" + (f"  (at its {at} bound)" if at else "")
        lines.append(f"  {b.key:<34} {v:11.4g} {f'[{b.low:g}, {b.high:g}]':>21} {unit(b.key):>7}  {where}")
    return lines, table


def binding_lines(binds: dict[str, dict], cost: float) -> str:
    """binding()'s findings as printed lines."""
    if not binds:
        return "  no parameter is at a bound: no bound binds the fit"
    lines = [f"  the bounds the fit met, each relaxed by {RELAX:.0%} of its range alone (objective {cost:.4g} "
             "at the fit):"]  # fmt: skip
    for key, b in binds.items():
        if b["relaxed_value"] is None:
            lines.append(
                f"    {key} {b['side']}: at {BOUNDS[key].low:g} {unit(key)}, which it cannot go below: a physical limit"
            )
            continue
        ratios = "" if b["ratios"] is None else ", ratios " + " ".join(f"{r:.3f}" for r in b["ratios"].values())
        verdict = "binds" if b["objective_change"] < 0 else "does not bind"
        lines.append(f"    {key} {b['side']} -> {b['relaxed_value']:.4g} {unit(key)}: objective "
                     f"{b['objective']:.4g} ({b['objective_change']:+.3g}), {verdict}{ratios}")  # fmt: skip
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``gyromj calibrate``'s options: the command line parses them, then calls :func:`run`."""
    parser.add_argument("scenario", nargs="?", default="launcher-vibration")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    parser.add_argument("--summary-json", metavar="FILE", help="write the figures to FILE as JSON")
    parser.add_argument("--figure", metavar="FILE.png", help="draw the four PSDs to FILE.png")
    parser.add_argument("--fit", action="store_true", help="calibrate the launcher's parameters inside their bounds")
    parser.add_argument("--out", metavar="FILE.toml", help="with --fit: the scenario with the parameters found")
    parser.add_argument("--generations", type=int, default=30, help="with --fit: differential evolution's generations")
    parser.add_argument("--popsize", type=int, default=8, help="with --fit: population per parameter (default 8)")
    parser.add_argument(
        "--workers", type=int, default=min(2, os.cpu_count() or 1), help="with --fit: local processes (default 2)"
    )
    parser.add_argument("--seed", type=int, default=0, help="with --fit: the search's seed")
    parser.add_argument(
        "--polish", action=argparse.BooleanOptionalAction, default=True,
        help="with --fit: polish the best point by a bounded quasi-Newton search, L-BFGS-B (default on)",
    )  # fmt: skip
    parser.add_argument(
        "--prior-weight", type=float, default=PRIOR_WEIGHT, metavar="W",
        help=f"with --fit: weight of the distance from the scenario's values (default {PRIOR_WEIGHT:g}; 0: none)",
    )  # fmt: skip
    parser.add_argument(
        "--force", action="store_true", help="replace existing outputs (once the new ones are complete)"
    )


def run(args: argparse.Namespace, argv: list[str]) -> int:
    """``gyromj calibrate``: the figures (and with --fit the search) on the parsed arguments; argv, the
    arguments as given, names the command in the header of the scenario --fit writes."""
    import tomllib

    from gyromj.outputs import check_distinct, check_file, replacing, write_text
    from gyromj.scenario import NAME_PATTERN, NAME_RULE, SEED_MAX, load, validate
    from gyromj.spectral import launcher_spectra

    if args.fit and not args.out:
        raise ValueError("--fit needs --out FILE.toml for the scenario with the parameters found")
    if args.out and not args.fit:
        raise ValueError("--out is the scenario --fit writes: give --fit with it")
    for flag, value, low in (("--generations", args.generations, 1), ("--popsize", args.popsize, 2),
                             ("--workers", args.workers, 1), ("--seed", args.seed, 0)):  # fmt: skip
        if value < low:
            raise ValueError(f"{flag} must be >= {low}, got {value}")
    if args.seed > SEED_MAX:  # differential evolution's generator takes no more
        raise ValueError(f"--seed must be at most {SEED_MAX}, got {args.seed}")
    if not (math.isfinite(args.prior_weight) and 0 <= args.prior_weight <= MAX_PRIOR_WEIGHT):
        raise ValueError(f"--prior-weight must be a number from 0 to {MAX_PRIOR_WEIGHT:g}, got {args.prior_weight:g}")
    cores = os.cpu_count() or 1
    if args.workers > cores:  # each worker is a Python process with MuJoCo loaded
        raise ValueError(f"--workers must be at most the {cores} cores here, got {args.workers}")
    if not args.fit:
        tuning = {"generations": "--generations", "popsize": "--popsize", "workers": "--workers", "seed": "--seed",
                  "prior_weight": "--prior-weight", "polish": "--no-polish"}  # fmt: skip
        defaults = argparse.ArgumentParser(add_help=False)
        add_arguments(defaults)
        given = [flag for dest, flag in tuning.items() if getattr(args, dest) != defaults.get_default(dest)]
        if given:
            raise ValueError(f"{given[0]} tunes the search: give --fit with it")
    if args.out:
        stem = Path(args.out).stem  # the written scenario's name: refused now, not after the search
        if not re.fullmatch(NAME_PATTERN, stem):
            raise ValueError(f"--out: the file's name {stem!r} names the scenario written: {NAME_RULE}")
    summary_path = check_file(args.summary_json, "--summary-json", args.force) if args.summary_json else None
    figure_path = check_file(args.figure, "--figure", args.force, (".png",)) if args.figure else None
    out_path = check_file(args.out, "--out", args.force, (".toml",)) if args.out else None
    check_distinct({"--summary-json": summary_path, "--figure": figure_path, "--out": out_path})
    s = load(args.scenario, args.set)
    launcher_spectra(s)  # refuses what the spectral model cannot take, before a search starts
    extra: dict = {}
    if args.fit:
        carried = carried_masses(s)
        for key, values in element_values(s, carried).items():
            b, start = BOUNDS[key], float(np.mean(values))
            if len(set(values)) > 1:
                what = ("scales the three inertias by one factor" if key.endswith("_scale")
                        else "moves the four elements together")  # fmt: skip
                print(f"  {key}: the search {what}, from their mean {start:.4g} {unit(key)} "
                      f"(now {', '.join(f'{v:.4g}' for v in values)})")  # fmt: skip
            if not b.low <= start <= b.high:
                print(f"  {key}: {start:.4g} {unit(key)} is outside its bound; the search starts from "
                      f"{_clip(b, start):g} and the distance is counted from there")  # fmt: skip
        start = time.perf_counter()
        values, cost, evaluations, objective = fit(
            args.scenario,
            args.set,
            args.generations,
            args.popsize,
            args.workers,
            args.seed,
            args.prior_weight,
            args.polish,
        )
        found = overrides(values, objective.base, objective.carried)
        # what follows is of the point as the file holds it (FIT_DIGITS digits), not of the search's floats
        written = validate(tomllib.loads(scenario_toml(args.scenario, [*args.set, *found], "", "written")))
        values = current_values(written, carried_masses(written))
        cost = objective(_to_search(values))
        command = " ".join(["gyromj", "calibrate", *argv])
        header = (
            f"{s.name}, calibrated by `{command}`\n({args.generations} generation(s), population "
            f"{args.popsize} per parameter, seed {args.seed}, prior weight {args.prior_weight:g}"
            f"{', polished' if args.polish else ''}):\n"
            f"{evaluations} evaluations of the spectral model, objective {cost:.4g}, in "
            f"{time.perf_counter() - start:.0f} s; bounds in docs/sources.md §4"
        )
        text = scenario_toml(args.scenario, [*args.set, *found], header, out_path.stem)
        distance = objective.distance(_to_search(values))
        figures_off = cost - args.prior_weight * distance
        print(f"calibrated in {time.perf_counter() - start:.0f} s: {evaluations} evaluations, objective {cost:.4g} "
              f"(the figures' mismatch {figures_off:.4g}, squared distance from the scenario's values "
              f"{distance:.4g} x weight {args.prior_weight:g})")  # fmt: skip
        lines, table = parameter_table(values)
        print("\n".join(lines))
        binds = binding(objective, values, {k: v["at_bound"] for k, v in table.items()})
        print(binding_lines(binds, cost))
        write_text(out_path, text, args.force)
        print(f"  scenario written to {out_path} (run it with: gyromj run {shlex.quote(str(out_path))})")
        s = load(str(out_path))
        extra = {"fit": {"parameters": table, "objective": cost, "evaluations": evaluations,
                         "mismatch": figures_off,
                         "prior_weight": args.prior_weight, "prior_distance": distance,
                         "scenario": str(out_path), "binding": binds}}  # fmt: skip
    start = time.perf_counter()
    spectra = launcher_spectra(s)
    seconds = time.perf_counter() - start
    _print_figures(spectra, seconds, f"scenario {s.name}")
    carried = carried_masses(s)
    outside = outside_bounds(s, carried)
    values = element_values(s, carried)
    shown = [f"{k} ({', '.join(f'{v:.4g}' for v in values[k])} {unit(k)}; bound {BOUNDS[k].low:g}-{BOUNDS[k].high:g}"
             f"{SET_BY.get(k.split('.')[1], '').format(body=k.split('.')[0])})" for k in outside]  # fmt: skip
    print(f"  parameters outside their bounds (docs/sources.md §4): {'; '.join(shown) if shown else 'none'}")
    if figure_path is not None:
        with replacing(figure_path, args.force) as temporary:
            figure(spectra, s.name, temporary)
        print(f"  figure written to {figure_path}")
    if summary_path is not None:
        figures = {**summary(spectra, seconds, outside), **extra}
        write_text(summary_path, json.dumps(figures, indent=2) + "\n", args.force)
        print(f"  summary written to {summary_path}")
    return 0
