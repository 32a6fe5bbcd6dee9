"""The paper's linear model against the engine's linearisation, entry by entry (``gyromj paper-model``).

Both are taken in the paper's configuration (gyromj.paper_model.PAPER_CONFIGURATION, gravity off), with
the gyros' frames negligibly light (the paper's assumption) or with their real inertias. Rows and columns
are scaled by the states' and inputs' ranges (control.*_max, the motors' limits) before comparing.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gyromj.paper_model import JOINTS, MOTORS, NEGLIGIBLE_FRAMES, PAPER_CONFIGURATION, paper_model, scaled_difference
from gyromj.scenario import Scenario, load

STATES = [*JOINTS, *(f"{j}_rate" for j in JOINTS)]


def paper_configuration(name_or_path: str, overrides: list[str], real_frames: bool) -> Scenario:
    extra = [] if real_frames else NEGLIGIBLE_FRAMES
    return load(name_or_path, [*overrides, *PAPER_CONFIGURATION, *extra])


def compare(s: Scenario) -> dict[str, Any]:
    """Largest relative difference over the paper's non-zero scaled entries, the engine's entries where
    the paper has none (their size relative to the largest scaled entry), and every differing entry."""
    from gyromj.controllers.feedback import state_limits
    from gyromj.controllers.linearize import controlled_subsystem
    from gyromj.model import build

    scene = build(s)
    scene.model.opt.gravity[:] = 0.0
    engine = controlled_subsystem(scene)
    paper = paper_model(s)
    x_max, u_max = state_limits(scene)
    _, entries = scaled_difference(paper.A, engine.A, paper.B, engine.B, x_max, u_max, floor=1e-12)
    names = {"A": STATES, "B": list(MOTORS)}

    def label(key):
        matrix, i, j = key
        return f"{matrix}[{STATES[i]}, {names[matrix][j]}]"

    scaled = {"A": engine.A * x_max[None, :] / x_max[:, None], "B": engine.B * u_max[None, :] / x_max[:, None]}
    largest = max(abs(scaled["A"]).max(), abs(scaled["B"]).max())
    # the paper's non-zero entries (above round-off: 1e-9 of the largest scaled entry)
    paper_scaled = {"A": paper.A * x_max[None, :] / x_max[:, None], "B": paper.B * u_max[None, :] / x_max[:, None]}
    pa = {(k, int(i), int(j)) for k, v in paper_scaled.items() for i, j in zip(*np.nonzero(abs(v) > 1e-9 * largest))}
    on_paper = {k: v for k, v in entries.items() if k in pa}
    # entries the paper does not have: how large they are against the largest scaled entry
    extra = {k: float(abs(scaled[k[0]][k[1], k[2]]) / largest) for k in entries if k not in pa}
    worst_extra = max(extra.values()) if extra else 0.0
    return {
        "max_entry_rel_diff": max(on_paper.values()),
        "entries_compared": len(on_paper),
        "engine_only_max_rel_size": worst_extra,
        "differing_entries": {label(k): v for k, v in sorted(on_paper.items(), key=lambda kv: -kv[1]) if v > 1e-3},
    }
