"""gyromj reproduce: every figure and table row comes from the runs; the committed report is current."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import pytest

from gyromj.reproduce import CLAIMS, STUDIES, parameter_hash, reproduce

COMMITTED = Path(__file__).resolve().parents[1] / "docs" / "reproduction" / "report.md"


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduction")
    start = time.time()
    report = reproduce(out, quick=True, progress=lambda line: None)
    return out, report, start


def test_every_table_row_comes_from_this_runs_summaries(quick):
    out, report, start = quick
    text = report.read_text()
    rows = [line for line in text.splitlines() if line.startswith("| ") and not line.startswith("| claim")]
    assert len(rows) == len(CLAIMS)
    assert "run failed" not in text
    summaries = {}
    for st in STUDIES:
        path = out / "summaries" / f"{st.key}.json"
        assert path.stat().st_mtime >= start  # written by this run
        summaries[st.key] = json.loads(path.read_text())
        if st.halve:
            assert (out / "summaries" / f"{st.key}-halved.json").stat().st_mtime >= start
    for claim, row in zip(CLAIMS, rows):
        value = claim.ours(summaries)
        shown = "none (not settled)" if value is None else f"{value:.4g}"
        assert shown in row, claim.claim  # the number in the row is the summary's
        assert "`gyromj " in row
    assert f"parameter hash `{parameter_hash()}`" in text


def test_every_figure_is_drawn_by_this_run(quick):
    out, report, start = quick
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report.read_text())
    assert len(figures) >= 30  # a regression guard: 38 in the quick run on 2026-12-17
    for figure in figures:
        path = out / figure
        assert path.is_file() and path.stat().st_mtime >= start, figure


def test_the_committed_report_is_of_the_current_parameters():
    text = COMMITTED.read_text()
    found = re.search(r"parameter hash `([0-9a-f]+)`", text)
    assert found, "the committed report has no parameter hash"
    assert found.group(1) == parameter_hash(), (
        "docs/reproduction/report.md was made from other parameters: run `gyromj reproduce --out "
        "docs/reproduction` (about 15 minutes) and commit it"
    )
    assert "QUICK RUN" not in text
