"""One process start of a confined restart, as the probes start it; prints its contact virial.

usage: python restart_read_once.py KIND RESTART STATE.h5 SCENE.yaml [--without-pair-reissue]
KIND: subc | kubc (dem.probes.restart_start) or periodic (dem.periodic_probe.cell_start).
--without-pair-reissue reads the restart as the project once did, without issuing the pair
model again, to show what the reproduction test counts.
Prints one JSON line {"kind", "virial_J": [6 floats]}.
"""
import json
import sys
from pathlib import Path

import numpy as np

import dem.engine as engine
from dem.config import load_config
from dem.engine import AtomTypes
from dem.material import Material
from dem.state import read_state

kind, restart, state_path, scene_path = sys.argv[1:5]
if "--without-pair-reissue" in sys.argv:
    issued = engine.pair_commands
    engine.pair_commands = lambda *a, **k: []  # restart_commands then sends no pair model
material = Material.from_yaml(Path(__file__).resolve().parents[2] / "inputs/materials/eglin_sand.yaml")
state, _ = read_state(state_path)
types = AtomTypes.from_state(state, material.poisson_ratio, material.restitution)
scene = load_config(scene_path, "scene")
if kind == "periodic":
    from dem.periodic_probe import cell_start
    model = cell_start(restart, scene, types, state["radius"], progress=lambda m: None, density=material.density,
                       reference_stress=1.0e6)()
else:
    from dem.probes import restart_start
    model = restart_start(restart, dict(scene, boundary=kind), 1.0e6, material.density, progress=lambda m: None,
                          types=types)()
print(json.dumps({"kind": kind, "virial_J": np.asarray(model.start_virial).tolist()}))
model.close()
