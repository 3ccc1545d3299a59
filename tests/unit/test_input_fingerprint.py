"""dem.run.input_fingerprint: the one key of every checkpoint and ledger (confinement, SUBC,
probes, paths).  A work folder written before must still be recognised, so the byte layout of
the hash is pinned here by writing it out by hand: files, then arrays (keys sorted), then the
JSON of [scene physics, *inputs]."""
from __future__ import annotations

import hashlib
import json

import numpy as np

from dem.run import input_fingerprint, scene_physics, types_record

SCENE = {"name": "s", "numerics": {"damping": 0.7}, "health": {"max_overlap": 0.1}, "output": {"every": 5}}


def test_layout_written_out_by_hand(tmp_path):
    restart = tmp_path / "r.restart"
    restart.write_bytes(np.random.default_rng(0).bytes(3 << 20))  # over one 1 MiB read chunk
    state = {"radius": np.array([1.0, 2.0]), "id": np.array([1, 2])}
    virial = np.arange(6.0)
    h = hashlib.sha256(restart.read_bytes())
    for key in ("id", "radius"):
        h.update(key.encode())
        h.update(state[key].tobytes())
    h.update(virial.tobytes())
    h.update(json.dumps([{"name": "s", "numerics": {"damping": 0.7}}, 1.0e6, 7], sort_keys=True).encode())
    assert input_fingerprint(SCENE, 1.0e6, 7, files=[restart], arrays=[state, virial]) == h.hexdigest()[:20]


def test_watch_blocks_left_out_physics_kept():
    key = input_fingerprint(SCENE, 1.0)
    watched = {**SCENE, "health": {"max_overlap": 0.5}, "output": {}}
    assert input_fingerprint(watched, 1.0) == key
    assert input_fingerprint({**SCENE, "numerics": {"damping": 0.6}}, 1.0) != key
    assert input_fingerprint(SCENE, 2.0) != key
    # a list of scenes hashes the list of their physics
    assert input_fingerprint([SCENE, watched], 1.0) == input_fingerprint([SCENE, SCENE], 1.0) != key
    assert scene_physics(SCENE) == {"name": "s", "numerics": {"damping": 0.7}}


def test_types_record():
    class Types:
        youngs_modulus, friction_coefficient = np.array([1e9, 2e9]), np.array([0.5])
        poisson_ratio, restitution = 0.25, 0.8
    assert types_record(Types) == [[1e9, 2e9], [0.5], 0.25, 0.8]
    assert types_record(None) is None
