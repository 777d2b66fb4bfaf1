"""Shared pytest configuration. Area-specific fixtures live in the area's own test files."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA


# Property tests are deterministic in CI and locally: the same examples every run, so a failure
# is reproducible (set VVPLAN_HYPOTHESIS=random to explore new examples).
try:
    import os

    from hypothesis import settings

    settings.register_profile("deterministic", derandomize=True, print_blob=True)
    settings.register_profile("random", derandomize=False, print_blob=True)
    settings.load_profile(os.environ.get("VVPLAN_HYPOTHESIS", "deterministic"))
except ImportError:  # pragma: no cover - hypothesis is a dev dependency
    pass
