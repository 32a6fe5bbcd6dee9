"""gyromj compare: the nonlinear scene against the engine's and the paper's linear models."""

from __future__ import annotations

import contextlib
import io
import json

import pytest
from mcap.reader import make_reader

from gyromj.cli import EXIT_BAD_INPUT, main


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    args = ["compare", "release", "--amplitudes", "0.001,0.05", "--duration", "0.6", "--out", str(out / "figs")]
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main([*args, "--summary-json", str(out / "s.json")]) == 0
    (out / "stderr.txt").write_text(err.getvalue())  # (what the progress test reads)
    return out, json.loads((out / "s.json").read_text())


def test_engine_linearisation_agrees_within_one_percent_at_a_milliradian(compared):
    _, summary = compared
    per_state = summary["details"]["engine_closed_loop@0.001"]["per_state"]
    angles = [n for n in summary["state_names"] if not n.endswith("_rate")]
    assert len(angles) == 7
    for name in angles:  # the claim, 1 % at 1 mrad; measured 0.014 % to 0.69 %
        assert per_state[name]["rms_error_rel"] <= 0.01, name
    # and the difference grows with the amplitude: the neglected terms are of second order, so the relative
    # error grows as the amplitude, 50x from 1 to 50 mrad; measured 52x, 25x is half of it
    rms = summary["rms_error_rel"]["engine_closed_loop"]
    assert rms["0.05"] > 25 * rms["0.001"]
    assert summary["linear_validity_amplitude_rad"] in (0.001, 0.05)


def test_summary_has_the_stable_keys(compared):
    _, summary = compared
    assert set(summary["rms_error_rel"]) == {
        "engine_closed_loop",
        "engine_open_loop",
        "paper_closed_loop",
        "paper_open_loop",
    }
    # the paper model's agreement as in test_paper_model: the stand-in frames' 1.7e-5 (6x), the real frames' 0.82
    assert summary["paper_model_ab_max_entry_rel_diff"] <= 1e-4
    assert summary["paper_model_ab_max_entry_rel_diff_real_frames"] > 0.5
    state = summary["details"]["engine_open_loop@0.05"]["per_state"]["platform_roll"]
    assert set(state) == {"rms_error_rel", "peak_error_rel", "rms_error", "first_exceeds_10pct_s"}


def test_one_mcap_per_case_with_a_topic_per_model(compared, capsys):
    out, summary = compared
    path = out / "figs" / "compare-closed_loop-0.001.mcap"
    # with the provenance every gyromj log carries: info said "scenario ?" of a comparison log before
    assert main(["info", str(path)]) == 0
    assert "scenario   release, seed 0, control.mode both" in capsys.readouterr().out
    with path.open("rb") as f:
        reader = make_reader(f)
        topics = {c.topic for c in reader.get_summary().channels.values()}
        first = next(reader.iter_messages(topics=["/engine/state"]))
    assert topics == {"/nonlinear/state", "/engine/state", "/paper/state"}
    assert set(json.loads(first[2].data)) == set(summary["state_names"])
    assert all(p.endswith(".png") for p in summary["figures"]) and len(summary["figures"]) == 5


def test_bad_input(tmp_path, capsys):
    assert main(["compare", "release", "--amplitudes", "0.01,x", "--out", str(tmp_path / "a")]) == EXIT_BAD_INPUT
    assert "--amplitudes" in capsys.readouterr().err
    assert main(["compare", "release", "--amplitudes", "2", "--out", str(tmp_path / "b")]) == EXIT_BAD_INPUT
    capsys.readouterr()
    assert main(["compare", "bump", "--amplitudes", "0.01", "--out", str(tmp_path / "c")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "fixed-base" in err and err.startswith("gyromj compare: scenario 'bump'")  # the command named once


def test_compare_shows_its_progress_with_the_time_left(compared):
    # a newcomer's finding: compare ran for a minute in silence. One line per case (2 amplitudes x 2
    # loops), the time left from the first on, none after the last
    out, _ = compared
    lines = [line for line in (out / "stderr.txt").read_text().splitlines() if line.startswith("  compare: ")]
    assert [line.split(",")[0] for line in lines] == [f"  compare: {i}/4 cases (amplitude" for i in range(1, 5)]
    assert all("s left" in line for line in lines[:-1]) and "s left" not in lines[-1]
