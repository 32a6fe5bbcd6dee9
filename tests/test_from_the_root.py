"""The clone's root is the package as installed: with the working directory there, ``python -m gyromj``,
the ``gyromj`` script, the README's Python example and ``gyromj bench --user-run`` work, and leave the
checkout as they found it (their outputs go to a temporary folder; ignored files such as __pycache__ may
appear)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
GYROMJ = str(Path(sys.executable).with_name("gyromj"))


def _status() -> str:
    return subprocess.run(["git", "status", "--porcelain"], cwd=REPO, capture_output=True, text=True,
                          check=True).stdout  # fmt: skip


@pytest.fixture
def at_the_root(tmp_path):
    """Commands run in the clone's root, with their outputs (TMPDIR, runs/ of a default path) under tmp_path;
    the checkout's git status the same after as before."""
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout: nothing to compare the checkout against")
    before = _status()
    env = {**os.environ, "TMPDIR": str(tmp_path), "PYTHONWARNINGS": "ignore"}

    def run(command: list[str], timeout: float = 120) -> subprocess.CompletedProcess:
        done = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)
        assert done.returncode == 0, f"{' '.join(command)} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
        return done

    yield run
    assert _status() == before, "the commands changed the checkout"


def readme_example() -> str:
    """The README's Python API example: its one ```python block."""
    blocks = re.findall(r"^```python\n(.*?)^```", (REPO / "README.md").read_text(), re.M | re.S)
    assert len(blocks) == 1, f"README.md has {len(blocks)} ```python blocks; this test runs the one example"
    return blocks[0]


def test_python_m_gyromj_and_the_script_from_the_root(at_the_root):
    out = at_the_root([sys.executable, "-m", "gyromj", "run", "bump", "--duration", "0.01", "--no-log"])
    assert "scenario bump" in out.stdout
    out = at_the_root([GYROMJ, "scenarios"])
    assert "bump" in out.stdout and "(default)" in out.stdout


def test_the_readme_python_example_from_the_root(at_the_root):
    """As the README gives it (its durations: bump's 3 s twice, battlefield's 5 s with its companion), by
    ``python -c``: the root is on sys.path, as in a notebook started there, and ``__main__``'s guard holds,
    so run_study's companion runs in its worker process."""
    example = readme_example()
    assert "gyromj.run_study" in example and '__name__ == "__main__"' in example
    at_the_root([sys.executable, "-c", example], timeout=240)


def test_the_readme_python_example_runs_nothing_when_a_worker_imports_it():
    # spawned workers import the user's script again (as __mp_main__): at its top level the example may
    # only import, define and guard, or each worker would run it all once more
    import ast

    for node in ast.parse(readme_example()).body:
        guard = isinstance(node, ast.If) and ast.unparse(node.test) == "__name__ == '__main__'"
        assert guard or isinstance(node, ast.Import | ast.ImportFrom | ast.FunctionDef), ast.unparse(node)


def test_bench_user_run_from_the_root(at_the_root):
    out = at_the_root([GYROMJ, "bench", "bump", "--duration", "0.02", "--repeats", "1", "--user-run", "0.02"])
    assert "gyromj run bump --duration 0.02` as a user starts it" in out.stdout
