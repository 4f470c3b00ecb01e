"""Shared fixtures: where the course scenes are, and the command's binary."""

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
SEED_SCENES = pathlib.Path(os.environ.get("RAYCAST_SHARED_DIR", REPO.parent / "shared")) / "seed-scenes"


def course_scene_names():
    """The course scenes that have golden images (empty when ../shared is absent)."""
    data = SEED_SCENES / "data"
    if not data.is_dir():
        return []
    return sorted(p.stem for p in data.glob("*.json") if (SEED_SCENES / "expected" / p.stem).is_dir())


@pytest.fixture
def seed_scenes():
    if not (SEED_SCENES / "data").is_dir():
        pytest.skip(f"course scenes not found at {SEED_SCENES} (../shared is absent)")
    return SEED_SCENES


@pytest.fixture(scope="session")
def raycast_cli():
    path = pathlib.Path(os.environ.get("RAYCAST_CLI", REPO / "build" / "release" / "raycast"))
    if not path.exists():
        pytest.skip(f"the raycast command is not built at {path}")
    return path
