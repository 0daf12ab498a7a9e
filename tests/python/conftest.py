"""Fixtures of the Python module's pytest suite: the bundled data and a scratch folder. The
module comes from PYTHONPATH (the build folder's python/, as ctest sets it) or where
scripts/setup.sh installed it."""
import os

import pytest

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "data-small")


@pytest.fixture
def data():
    return lambda name: os.path.join(DATA, name)


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path
