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


def subc_confined_restart(work, material, n_grains, sigma_c, bins, seed):
    """Restart (path) of n_grains Eglin grains box-confined, then SUBC-confined at sigma_c (Pa).

    Seeds seed (source and draw) and seed + 1 (placement); files go into ``work``.
    """
    from dem.cloud import draw_realization, write_source_model
    from dem.config import load_config
    from dem.confine import confine
    from dem.micro_run import subc_confine

    src = work / "source.h5"
    write_source_model(src, material, 20_000, seed=seed, chunk=20_000)
    grains = draw_realization(src, n_grains, seed=seed, realization=0)
    box = load_config(ROOT / "inputs/scenes/box_confine.yaml", "scene")
    confine(grains, material, box, sigma_c, bins, seed=seed + 1, workdir=work,
            restart_path=str(work / "box.restart"), progress=lambda m: None)
    subc = load_config(ROOT / "inputs/scenes/subc_confine.yaml", "scene")
    run, _ = subc_confine(str(work / "box.restart"), subc, sigma_c, material.density, progress=lambda m: None)
    with run:
        run.write_restart(str(work / "subc.restart"))
    return str(work / "subc.restart")
