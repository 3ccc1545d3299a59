"""The source model and the ab-initio realizations drawn from it (dissertation ch. 3, steps 1-2).

Step 1: a large "source model" of independently sampled grains (the dissertation's 1e8-grain
"make cloud"; its positions play no role, so only the per-grain properties are stored),
written compressed and chunked to HDF5 so that it never has to fit in memory.
Step 2: a realization of n grains is n indices drawn with replacement
(``Generator.choice(..., replace=True)``) from the source, and the grains at those indices.

Seeds: every random stream comes from ``numpy.random.default_rng([study_seed, *key])`` with a
key that names what is drawn (source chunk, or realization size and number), so any one
realization can be regenerated alone and streams never overlap.
"""
from __future__ import annotations

import numpy as np
import h5py

from dem.material import GRAIN_FIELDS, Material, sample_grains
from dem.state import atomic_path

SOURCE_STREAM = 1
REALIZATION_STREAM = 2


def rng_for(study_seed: int, *key: int) -> np.random.Generator:
    """The seeded Generator of one named stream of a study."""
    return np.random.default_rng([int(study_seed), *map(int, key)])


def write_source_model(path, material: Material, n_grains: int, seed: int, chunk: int = 1_000_000,
                       attrs: dict | None = None, progress=None) -> None:
    """Sample ``n_grains`` grains chunk by chunk into HDF5 ``path`` (datasets per GRAIN_FIELDS).

    Memory stays O(chunk); chunk c uses stream [seed, SOURCE_STREAM, c].
    """
    if n_grains < 1:
        raise ValueError(f"source model size must be >= 1, got {n_grains}")
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as h5:
            h5_chunk = min(chunk, n_grains, 262_144)
            dsets = {name: h5.create_dataset(name, shape=(n_grains,), dtype="f8", chunks=(h5_chunk,),
                                             compression="gzip", compression_opts=4, shuffle=True)
                     for name in GRAIN_FIELDS}
            for c, start in enumerate(range(0, n_grains, chunk)):
                stop = min(start + chunk, n_grains)
                grains = sample_grains(material, rng_for(seed, SOURCE_STREAM, c), stop - start)
                for name in GRAIN_FIELDS:
                    dsets[name][start:stop] = grains[name]
                if progress:
                    progress(f"[source] {stop}/{n_grains} grains")
            for key, value in (attrs or {}).items():
                h5.attrs[key] = value
            h5.attrs["n_grains"] = n_grains


def draw_realization(source_path, n: int, seed: int, realization: int) -> dict[str, np.ndarray]:
    """Draw realization number ``realization`` of ``n`` grains from the source model.

    Returns (n,) arrays: every GRAIN_FIELDS entry plus ``source_index`` (int64).  The same
    (seed, n, realization) always gives the same arrays.
    """
    if n < 1:
        raise ValueError(f"realization size must be >= 1, got {n}")
    with h5py.File(source_path, "r") as h5:
        n_source = int(h5.attrs["n_grains"])
        rng = rng_for(seed, REALIZATION_STREAM, n, realization)
        index = rng.choice(n_source, size=n, replace=True)
        # h5py reads strictly increasing indices only: read each distinct grain once
        unique, inverse = np.unique(index, return_inverse=True)
        out = {name: h5[name][unique][inverse] for name in GRAIN_FIELDS}
    out["source_index"] = index.astype(np.int64)
    return out
