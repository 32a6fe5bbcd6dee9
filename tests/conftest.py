"""Fixtures shared by the tests (helpers live in helpers.py)."""

import atexit
import os
import shutil
import tempfile

import numpy as np
import pytest
from hypothesis import configuration, settings

# Hypothesis keeps its files in a folder of its own, not the checkout's .hypothesis/, and no example
# database: every run draws afresh (each test's examples are few, and reproducible by its seed output).
_HYPOTHESIS_HOME = tempfile.mkdtemp(prefix="gyromj-hypothesis-")
atexit.register(shutil.rmtree, _HYPOTHESIS_HOME, ignore_errors=True)
configuration.set_hypothesis_home_dir(_HYPOTHESIS_HOME)
settings.register_profile("gyromj", database=None, print_blob=True)
settings.load_profile("gyromj")


@pytest.fixture(scope="session", autouse=True)
def _run_in_a_temporary_folder(tmp_path_factory):
    """The suite runs in a folder of its own: what a command writes by default (runs/, MuJoCo's
    MUJOCO_LOG.TXT) lands there, and the checkout is left as it was."""
    before = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("cwd"))
    yield
    os.chdir(before)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20100101)
