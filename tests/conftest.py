from pathlib import Path

import pytest


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path, monkeypatch):
    """Every test gets its own operator cache, so results never leak between tests."""
    monkeypatch.setenv("PARTIALMATCH_CACHE", str(tmp_path / "cache"))


@pytest.fixture(scope="session")
def data_root() -> Path:
    """The real benchmark data (``PARTIAL_DATA_DIR``, default ``../shared/data``); skips when absent."""
    from partialmatch.datasets import data_root as find

    root = find()
    if root is None:
        pytest.skip("real benchmark data not found: set PARTIAL_DATA_DIR to the folder holding shrec16/, pfarm/, faust/")
    return root
