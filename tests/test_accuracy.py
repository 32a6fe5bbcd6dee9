"""``gyromj accuracy``: the timestep study against RK4's error laws, its command line and its choice."""

from __future__ import annotations

import json
import math

import pytest

from gyromj.accuracy import GATES, LADDER, study
from gyromj.cli import main
from gyromj.parameters import Sim


def rk4_amplitude_factor(theta: float) -> float:
    """|R(i theta)|: RK4's stability function R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 on an oscillation."""
    z = 1j * theta
    return abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


def test_the_study_measures_rk4s_error_laws_and_its_gates_judge_them(tmp_path, capsys):
    # Two coarse steps (cheap): the free nutation decays by RK4's factor |R(i w h)| a step, ln|R| / h a
    # second (about (w h)^6 / (144 h), 2^5 = 32 times more at twice the step); both fail the 0.5 %/s gate,
    # so the study recommends none.
    out = tmp_path / "study"
    assert main(["accuracy", "--ladder", "2.5e-4,5e-4", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    result = json.loads((out / "accuracy.json").read_text())
    assert (out / "accuracy.png").stat().st_size > 10_000
    assert result["reference_timestep_s"] == pytest.approx(2.5e-4 / 4, rel=1e-12)
    assert [row["steps_per_control_period"] for row in result["rows"]] == [4, 2]
    for row in result["rows"]:
        h = row["timestep_s"]
        theta = 2 * math.pi * result["nutation_hz"]["1"] * h
        # measured within 6e-6 (2.5e-4 s) and 2e-6 (5e-4 s); 1e-4 is 16x
        expected = -math.log(rk4_amplitude_factor(theta)) / h
        assert row["errors"]["nutation_amplitude"] == pytest.approx(expected, rel=1e-4)
        assert "nutation_amplitude" in row["failed_gates"]
        assert set(row["errors"]) == set(GATES)
        assert all(v >= 0 for v in row["errors"].values())
    assert result["recommended_timestep_s"] is None
    assert "no timestep of the ladder holds every gate" in printed
    # the folder is not replaced without --force
    assert main(["accuracy", "--ladder", "5e-4", "--out", str(out)]) == 2
    assert "--out" in capsys.readouterr().err


@pytest.mark.parametrize(
    "ladder, names",
    [("abc", "not a comma-separated list"), ("3e-4", "does not divide"), ("0", "between 0"), ("", "at least one")],
)
def test_a_bad_ladder_is_one_line_naming_the_flag(capsys, ladder, names):
    assert main(["accuracy", "--ladder", ladder]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--ladder" in err and names in err, err


@pytest.mark.slow
def test_the_default_timestep_is_the_studys_choice():
    # The whole ladder (about 45 s on 2 cores): the default is the largest step that holds every gate.
    result = study(LADDER)
    assert result["recommended_timestep_s"] == Sim().timestep
    larger = [r for r in result["rows"] if r["timestep_s"] > Sim().timestep]
    assert larger and all(r["failed_gates"] for r in larger)
