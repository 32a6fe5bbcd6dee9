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


def test_the_commit_recorded_is_the_running_packages_own_and_says_when_it_is_dirty(tmp_path):
    # The package's source copied into a new git checkout (tracked and committed): its commit, clean, then
    # marked once a tracked file changes; the same source in an untracked folder of that checkout (as a
    # wheel in a virtual environment inside a clone) is no checkout's commit: "unknown".
    import shutil
    import subprocess
    import sys

    import gyromj

    source = Path(gyromj.__file__).parent
    repo = tmp_path / "repo"
    shutil.copytree(source, repo / "gyromj", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(source, repo / "venv" / "site" / "gyromj", ignore=shutil.ignore_patterns("__pycache__"))
    (repo / ".gitignore").write_text("venv/\n")
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-C", str(repo)]
    for args in (["init", "-q"], ["add", "gyromj", ".gitignore"], ["commit", "-qm", "c"]):
        subprocess.run([*git, *args], check=True)
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()

    def recorded(site: Path) -> str:
        code = "from gyromj.outputs import git_commit; print(git_commit())"
        run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                             env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(site)}, check=True)  # fmt: skip
        return run.stdout.strip()

    assert recorded(repo) == head
    (repo / "gyromj" / "names.py").write_text((repo / "gyromj" / "names.py").read_text() + "\n# changed\n")
    assert recorded(repo) == head + " (with uncommitted changes)"
    assert recorded(repo / "venv" / "site") == "unknown"
