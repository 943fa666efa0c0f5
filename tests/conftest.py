"""Make the shared test helpers (tests/helpers/) importable from every test folder."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "helpers"))


@pytest.fixture
def saved_figures(monkeypatch):
    """stem name -> matplotlib Figure of every figure saved during the test (tests/helpers/figure_spy.py)."""
    import figure_spy

    return figure_spy.capture(monkeypatch)
