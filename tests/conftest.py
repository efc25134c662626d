"""Shared fixtures. Real Cornell samples are read from ../shared (never copied here)."""

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from filelock import FileLock

from agn_lite.grasp import Grasp
from agn_lite.synthetic import ensure_dataset

from .samples import write_sample

# jsonschema (imported by nbformat) checks the "iri" format with rfc3987_syntax when it is
# installed, which builds a grammar at import: about 5 s of CPU in every test run. No schema
# the tests validate (nbformat's) uses that format, so this process goes without it.
sys.modules.setdefault("rfc3987_syntax", None)

REPO = Path(__file__).resolve().parents[1]
CORNELL_SAMPLE = REPO.parent / "shared" / "data" / "cornell-sample"


@pytest.fixture(scope="session")
def cornell_dir() -> Path:
    """The 60 real Cornell samples beside the project; tests using them skip when absent."""
    if not any(CORNELL_SAMPLE.glob("pcd*cpos.txt")):
        pytest.skip(f"real Cornell samples not found at {CORNELL_SAMPLE}")
    return CORNELL_SAMPLE


@pytest.fixture(scope="session")
def synthetic_data(tmp_path_factory) -> Path:
    """The embedded synthetic set (``data/synthetic``), generated on first use, once.

    Under pytest-xdist every worker has its own session: a lock in the folder above the
    worker's temporary folder (the run's, shared by its workers) makes the first worker
    generate the set while the others wait, instead of each generating it at once on a
    fresh clone.
    """
    with FileLock(tmp_path_factory.getbasetemp().parent / "synthetic-data.lock"):
        return ensure_dataset(progress=False)


def folder_state(folder: Path) -> dict:
    """Every path under ``folder`` with its size and modification time: a write, a new or a removed file shows."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(folder.rglob("*"))}


@pytest.fixture(scope="session")
def shared_tiny_dataset(tmp_path_factory) -> Path:
    """Twelve painted 640x480 samples, written once per run (see ``tiny_dataset``)."""
    folder = tmp_path_factory.mktemp("shared") / "tiny"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for i in range(12):
        x, y = rng.uniform(250, 390), rng.uniform(190, 290)
        write_sample(folder, f"{100 + i:04d}", [Grasp(x, y, rng.uniform(-1.5, 1.5), 50, 25)])
    return folder


@pytest.fixture
def tiny_dataset(shared_tiny_dataset) -> Path:
    """Twelve painted 640x480 samples: enough to split, train a few steps and evaluate.

    One folder for the whole run, so read it only: a test that writes into it, deletes
    from it or corrupts a file takes ``tiny_dataset_copy``. A test that changes it
    anyway fails here, after it ran, rather than some later test that reads it.
    """
    before = folder_state(shared_tiny_dataset)
    yield shared_tiny_dataset
    changed = folder_state(shared_tiny_dataset) != before
    assert not changed, "this test changed the shared tiny_dataset: give it tiny_dataset_copy instead"


@pytest.fixture
def tiny_dataset_copy(shared_tiny_dataset, tmp_path) -> Path:
    """A copy of ``tiny_dataset`` of this test's own, in ``tmp_path / "tiny"``, to change at will."""
    return Path(shutil.copytree(shared_tiny_dataset, tmp_path / "tiny"))
