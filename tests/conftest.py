"""Shared fixtures; expensive simulation happens once per test session."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import stepcast  # noqa: F401  (picks MuJoCo's offscreen backend before a test module imports it)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def human_c3d() -> Path:
    """The real Vicon recording in shared/data (beside the checkout, as CI lays it out)."""
    candidates = [ROOT.parent / "shared" / "data", ROOT / "shared" / "data"]
    if os.environ.get("STEPCAST_SHARED_DATA"):
        candidates.insert(0, Path(os.environ["STEPCAST_SHARED_DATA"]))
    for folder in candidates:
        path = folder / "c3d-human-walk" / "overground_walk.c3d"
        if path.is_file():
            return path
    message = f"shared/data/c3d-human-walk/overground_walk.c3d not found in {candidates}"
    if os.environ.get("CI"):
        pytest.fail(message)  # CI lays shared/ beside the clone: missing there is a real failure
    pytest.skip(message)


@pytest.fixture(scope="session")
def ariane_session(tmp_path_factory) -> Path:
    """One minute of ariane's random walking, captured (seed 7): shared by every test that reads a
    session, so that it is simulated once."""
    from stepcast.robot.individuals import ariane
    from stepcast.sim.session import walk_session

    out = tmp_path_factory.mktemp("sessions") / "ariane-7"
    walk_session(ariane(), minutes=1.0, seed=7, out=out)
    return out
