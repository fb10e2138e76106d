import os

import pytest

from cmctd.worlds import load_world


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path, monkeypatch):
    """Every test gets its own CMCTD_HOME, so no test reads or writes the user's cache."""
    monkeypatch.setenv("CMCTD_HOME", str(tmp_path / "cmctd-home"))


@pytest.fixture(scope="session")
def medium():
    return load_world("medium")


@pytest.fixture(scope="session")
def giant():
    return load_world("giant")


def pytest_configure(config):
    os.environ.setdefault("MPLBACKEND", "Agg")
