"""The paper's linear model (eqs. 4.1-4.2, physics-corrected) against the engine's linearisation."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import gyromj.paper_model as paper_module
from gyromj.cli import main
from gyromj.compare_matrices import compare, paper_configuration


def test_the_paper_model_does_not_import_mujoco():
    for module in (paper_module, __import__("gyromj.scenario").scenario, __import__("gyromj.parameters").parameters):
        tree = ast.parse(Path(module.__file__).read_text())
        names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        names |= {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert not any(name.split(".")[0] == "mujoco" for name in names), module.__name__


def test_gyroscopic_matrix_is_skew_and_inertia_symmetric():
    pm = paper_module.paper_model(paper_configuration("rest", [], real_frames=False))
    # the entries are the parameters themselves, placed in pairs: exact, no round-off
    assert np.array_equal(pm.G, -pm.G.T)
    assert np.array_equal(pm.M, pm.M.T) and np.all(np.linalg.eigvalsh(pm.M) > 0)


# The paper's frames are massless; the engine's stand-ins (NEGLIGIBLE_FRAMES) keep 1e-9 kg m^2 each, and the
# two frames about a gimbal axis add 2e-9 / J_gk to the entries the paper divides by J_gk: that is the whole
# difference (unchanged with the engine's differencing steps tenfold smaller).
STAND_INS = 2e-9


def test_paper_model_matches_the_engine_in_the_paper_configuration():
    s = paper_configuration("rest", [], real_frames=False)
    result = compare(s)
    assert result["entries_compared"] >= 30  # 32 measured: the paper's non-zero entries of A and B
    # the stand-ins' share, 1.6667e-5: measured 1.66726e-5 (3.6e-4 off it); 2e-3 is 5.5x
    assert result["max_entry_rel_diff"] == pytest.approx(STAND_INS / s.gyro1.rotor_equatorial_inertia, rel=2e-3)
    # the engine has no term the paper lacks: measured 5.4e-7 of the largest entry; 3e-6 is 5.5x
    assert result["engine_only_max_rel_size"] <= 3e-6


def test_and_keeps_matching_with_inertias_and_spin_perturbed(rng):
    # the paper's model recomputed from each perturbed parameter set, never fitted to the engine
    for _ in range(3):
        f = lambda: float(rng.uniform(0.8, 1.2))  # noqa: E731
        # a rigid rotor needs J_go <= 2 J_gk (the triangle inequality of principal inertias)
        jgk = 1.2e-4 * f()
        jgo1, jgo2 = (min(2.25e-4 * f(), 1.95 * jgk) for _ in range(2))
        overrides = [
            f"gyro1.rotor_equatorial_inertia={jgk}", f"gyro2.rotor_equatorial_inertia={jgk}",
            f"gyro1.rotor_polar_inertia={jgo1}", f"gyro2.rotor_polar_inertia={jgo2}",
            f"gyro1.spin_rate={2513.27 * f()}", f"gyro2.spin_rate={2513.27 * f()}",
            f"platform.inertia=[{0.06 * f()}, {0.06 * f()}, {0.10 * f()}]",
            f"platform.payload_inertia=[{0.071 * f()}, {0.071 * f()}, {0.104 * f()}]",
            f"platform.inner_frame_inertia=[{0.10 * f()}, {0.09 * f()}, {0.12 * f()}]",
            f"platform.outer_frame_inertia=[{0.18 * f()}, {0.18 * f()}, {0.22 * f()}]",
        ]  # fmt: skip
        result = compare(paper_configuration("rest", overrides, real_frames=False))
        assert result["max_entry_rel_diff"] == pytest.approx(STAND_INS / jgk, rel=2e-3), overrides  # as above


def test_with_real_frames_the_differences_are_the_frames_inertia():
    # The gimbal rows carry the frames' inertia the paper neglects: on the inner gimbal J_gk + I_inner,
    # so the paper's 1/J_gk is off by I_inner / (J_gk + I_inner).
    s = paper_configuration("rest", [], real_frames=True)
    result = compare(s)
    jgk, inner = s.gyro1.rotor_equatorial_inertia, s.gyro1.inner_frame_inertia[1]
    expected = inner / (jgk + inner)
    # measured 0.62466 against 0.625 (5.4e-4 off); 3e-3 is 5.5x
    assert result["differing_entries"]["B[gyro1_inner_rate, gyro1_inner]"] == pytest.approx(expected, rel=3e-3)
    assert result["max_entry_rel_diff"] > 0.5  # the frames' inertia is no detail: 0.82 measured


def test_paper_model_command(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["paper-model", "rest", "--summary-json", str(out)]) == 0
    import json

    summary = json.loads(out.read_text())
    # the stand-in frames' 1.7e-5 (above), 6x; with the real frames 0.82
    assert summary["paper_model_ab_max_entry_rel_diff"] <= 1e-4
    assert summary["paper_model_ab_max_entry_rel_diff_real_frames"] > 0.5
    assert "real gyro frames" in capsys.readouterr().out
