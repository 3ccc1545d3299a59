"""Shared test fixtures: project paths and the Eglin sand material card."""
from contextlib import contextmanager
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
    """(restart path, AtomTypes) of n_grains Eglin grains box-confined, then SUBC-confined at
    sigma_c (Pa).  Pass the types to every MicroRun of the restart: the pair model is then
    issued again after read_restart, as the workflow does.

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
    from dem.engine import AtomTypes

    result = confine(grains, material, box, sigma_c, bins, seed=seed + 1, workdir=work,
                     restart_path=str(work / "box.restart"), progress=lambda m: None)
    types = AtomTypes.from_state(result.arrays, material.poisson_ratio, material.restitution)
    subc = load_config(ROOT / "inputs/scenes/subc_confine.yaml", "scene")
    run, _ = subc_confine(str(work / "box.restart"), subc, sigma_c, material.density, progress=lambda m: None,
                          types=types)
    with run:
        run.write_restart(str(work / "subc.restart"))
    return str(work / "subc.restart"), types


def periodic_confined_restart(work, material, scene, n_grains, sigma_c, bins, seed=3):
    """(restart path, state arrays) of n_grains sampled grains confined in a periodic cell."""
    import numpy as np

    from dem.confine import confine
    from dem.material import sample_grains

    grains = sample_grains(material, np.random.default_rng(seed), n_grains)
    restart = work / "confined.restart"
    result = confine(grains, material, scene, sigma_c, bins, seed=1, workdir=work / "w",
                     restart_path=str(restart), progress=lambda m: None)
    return restart, result.arrays


def fcc_block_data(work, radius, density, cells):
    """(LAMMPS data file, (3,2) bounds in m) of cells^3 FCC unit cells of touching equal spheres of
    ``radius`` (m), one atom type, centred at the origin with four radii of clearance to the box."""
    import numpy as np
    from dem.engine import write_data_file
    a = 4.0 * radius / np.sqrt(2.0)
    m = 2 * cells + 1
    g = np.stack(np.meshgrid(*[np.arange(m)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = (g[g.sum(1) % 2 == 0] - cells) * (a / 2.0)
    half = cells * a / 2.0 + 4.0 * radius
    bounds = np.array([[-half, half]] * 3)
    data = Path(work) / "fcc.data"
    write_data_file(data, x, np.full(len(x), radius), np.ones(len(x), dtype=int), density, bounds, 1)
    return data, bounds


def benchmark_module(name):
    """The script benchmarks/<name>.py as a module (benchmarks/ on sys.path: the scripts import
    one another)."""
    import importlib.util
    import sys

    if str(ROOT / "benchmarks") not in sys.path:
        sys.path.insert(0, str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location(name, ROOT / f"benchmarks/{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def scene_copy(name):
    """A deep copy of the validated scene inputs/scenes/<name>.yaml, free to modify."""
    import copy

    from dem.config import load_config
    return copy.deepcopy(load_config(ROOT / f"inputs/scenes/{name}.yaml", "scene"))


@pytest.fixture(scope="session")
def hep_library():
    """The HEP library fit DSOIL3 (SI units)."""
    from analysis import hep
    return hep.load_params(ROOT / "inputs/hep/dsoil3.yaml")


@pytest.fixture(scope="session")
def hep_demo_params(hep_library):
    """Library fit with a demo-like bulk curve: Region 1 of positive width (mu1 = 0.0125), both
    power exponents > 1 (4.9 and 6.25), void closure at 600 MPa."""
    return hep_library.replace(K_0=800e6, P_1=10e6, K_1=300e6, mu_2=0.2, P_2=150e6, K_2=2500e6,
                               mu_c=0.3, P_c=600e6, K_c=15000e6)


class CheckpointKill(KeyboardInterrupt):
    """The stand-in for a SIGKILL right after a checkpoint is on disk."""


@contextmanager
def killed_after_checkpoint(kill_after=None, record=lambda state: state["step"]):
    """Record ``record(state)`` of every checkpoint (dem.run.Checkpoint) written inside the
    block, in the list it yields; with kill_after = K, raise CheckpointKill right after the
    K-th is committed: what a SIGKILL anywhere before the next checkpoint leaves behind."""
    from dem.run import Checkpoint

    saves, original = [], Checkpoint.save

    def save(self, engine, state):
        original(self, engine, state)
        saves.append(record(state))
        if kill_after is not None and len(saves) == kill_after:
            raise CheckpointKill("killed after a checkpoint")

    Checkpoint.save = save
    try:
        yield saves
    finally:
        Checkpoint.save = original
