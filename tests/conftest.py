"""Shared fixtures. Real Cornell samples are read from ../shared (never copied here)."""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
CORNELL_SAMPLE = REPO.parent / "shared" / "data" / "cornell-sample"


@pytest.fixture(scope="session")
def cornell_dir() -> Path:
    """The 60 real Cornell samples beside the project; tests using them skip when absent."""
    if not any(CORNELL_SAMPLE.glob("pcd*cpos.txt")):
        pytest.skip(f"real Cornell samples not found at {CORNELL_SAMPLE}")
    return CORNELL_SAMPLE
