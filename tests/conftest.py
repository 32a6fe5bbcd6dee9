"""Fixtures shared by the tests (helpers live in helpers.py)."""

import os

import numpy as np
import pytest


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
