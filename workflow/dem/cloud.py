"""The source model and the ab-initio realizations drawn from it (dissertation ch. 3, steps 1-2).

Step 1: a large "source model" of independently sampled grains (the dissertation's 1e8-grain
"make cloud"; its positions play no role, so only the per-grain properties are stored),
written compressed and chunked to HDF5 so that it never has to fit in memory.
Step 2: a realization of n grains is n indices drawn with replacement
(``Generator.choice(..., replace=True)``) from the source, and the grains at those indices.

Comminuted ensembles (dissertation ch. 5, "Comminution due to Grain Fragmentation"): the
source model of a comminuted sand is sampled the same way from the material card with its
diameter distribution replaced by the empirical PSD of a crushed ensemble at one pressure level
(:func:`write_comminuted_source_model`); realizations are then drawn from it exactly as from
the virgin source.

Seeds: every random stream comes from ``numpy.random.default_rng([study_seed, *key])`` with a
key that names what is drawn (source chunk, or realization size and number; a comminuted
source adds its level), so any one realization can be regenerated alone and streams never
overlap.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import h5py

from dem.material import GRAIN_FIELDS, EmpiricalPSD, Material, sample_grains
from dem.state import atomic_path, hdf5_attribute

SOURCE_STREAM = 1
REALIZATION_STREAM = 2
COMMINUTED_SOURCE_STREAM = 7  # key (7, level in Pa, chunk); 3, 5, 6: placement, crushing, path fragments


def rng_for(study_seed: int, *key: int) -> np.random.Generator:
    """The seeded Generator of one named stream of a study."""
    return np.random.default_rng([int(study_seed), *map(int, key)])


def write_source_model(path, material: Material, n_grains: int, seed: int, chunk: int = 1_000_000,
                       attrs: dict | None = None, progress=None, stream: tuple = (SOURCE_STREAM,)) -> None:
    """Sample ``n_grains`` grains chunk by chunk into HDF5 ``path`` (datasets per GRAIN_FIELDS).

    Memory stays O(chunk); chunk c uses stream [seed, *stream, c].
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
                grains = sample_grains(material, rng_for(seed, *stream, c), stop - start)
                for name in GRAIN_FIELDS:
                    dsets[name][start:stop] = grains[name]
                if progress:
                    progress(f"[source] {stop}/{n_grains} grains")
            for key, value in (attrs or {}).items():
                h5.attrs[key] = hdf5_attribute(value)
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


def write_comminuted_source_model(path, material: Material, diameters, masses, level_Pa: float, n_grains: int,
                                  seed: int, chunk: int = 1_000_000, attrs: dict | None = None,
                                  progress=None) -> EmpiricalPSD:
    """Source model of the sand comminuted at ``level_Pa``: ``n_grains`` grains whose diameters
    follow the crushed ensemble's PSD, the other properties the material card's distributions.

    diameters (k,) m and masses (k,) kg (book masses) are every grain of the crushed ensemble at
    that level (all its realizations pooled).  The diameter distribution is
    :meth:`dem.material.EmpiricalPSD.from_book_masses` at the card's density: the number
    distribution whose mass-passing curve is the crushed one (a realization of n grains is n
    draws by number, as from the virgin source).  Grains below the comminution limit d_min are
    drawn as often as the crushed ensemble holds them: fragments never are below it (the
    crushing drops them and books their mass by its density rule, which the weights carry on),
    and the virgin grains below it are kept as the virgin ensembles keep them.
    Stream [seed, COMMINUTED_SOURCE_STREAM, level in Pa, chunk].  Returns the PSD.
    """
    if not (np.isfinite(level_Pa) and level_Pa > 0):
        raise ValueError(f"level_Pa must be a positive stress in Pa, got {level_Pa!r}")
    psd = EmpiricalPSD.from_book_masses(diameters, masses, material.density)
    comminuted = dataclasses.replace(material, name=f"{material.name} comminuted at {level_Pa / 1e6:g} MPa",
                                     diameter=psd)
    write_source_model(path, comminuted, n_grains, seed, chunk=chunk, progress=progress,
                       attrs={**(attrs or {}), "comminution_level_Pa": float(level_Pa),
                              "psd_grains": int(np.size(diameters)), "psd_distinct_diameters": int(psd.diameters.size)},
                       stream=(COMMINUTED_SOURCE_STREAM, int(round(level_Pa))))
    return psd
