"""Shared fixtures. Real Cornell samples are read from ../shared (never copied here)."""

from pathlib import Path

import numpy as np
import pytest

from agn_lite.grasp import Grasp

from .samples import write_sample

REPO = Path(__file__).resolve().parents[1]
CORNELL_SAMPLE = REPO.parent / "shared" / "data" / "cornell-sample"


@pytest.fixture(scope="session")
def cornell_dir() -> Path:
    """The 60 real Cornell samples beside the project; tests using them skip when absent."""
    if not any(CORNELL_SAMPLE.glob("pcd*cpos.txt")):
        pytest.skip(f"real Cornell samples not found at {CORNELL_SAMPLE}")
    return CORNELL_SAMPLE


@pytest.fixture
def tiny_dataset(tmp_path) -> Path:
    """Twelve painted 640x480 samples: enough to split, train a few steps and evaluate."""
    folder = tmp_path / "tiny"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for i in range(12):
        x, y = rng.uniform(250, 390), rng.uniform(190, 290)
        write_sample(folder, f"{100 + i:04d}", [Grasp(x, y, rng.uniform(-1.5, 1.5), 50, 25)])
    return folder
