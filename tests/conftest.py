"""Shared test fixtures: project paths and the Eglin sand material card."""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def eglin():
    from dem.material import Material
    return Material.from_yaml(ROOT / "inputs/materials/eglin_sand.yaml")


@pytest.fixture(scope="session")
def periodic_scene():
    from dem.config import load_config
    return load_config(ROOT / "inputs/scenes/periodic_confine.yaml", "scene")


@pytest.fixture(scope="session")
def box_scene():
    from dem.config import load_config
    return load_config(ROOT / "inputs/scenes/box_confine.yaml", "scene")
