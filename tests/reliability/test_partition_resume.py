"""A partition probe job killed after its K-th finished subdomain and run again probes only the
rest, and writes the rows of the uninterrupted job bit for bit (wall-clock columns aside).

dem.partition.run_subdomain_probes_rule commits every finished subdomain's rows to a
dem.run.Ledger in ``<output>.work``; each subdomain starts from its own state file, so the
subdomains a resumed job probes are those of the uninterrupted one.  The kill is a
KeyboardInterrupt raised right after the K-th commit, what a SIGKILL anywhere before the
next commit leaves behind.  Granular hold and probes are chaotic (a 1e-13 change of one
contact force ends a probe at another packing), so anything short of the same computation
would show in the moduli.
"""
import copy
import json

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT, scene_copy

pytestmark = pytest.mark.slow

N_GRAINS = 250   # the parent; k = 2 cuts it into subdomains of ~31 grains
N_SUBDOMAINS = 3  # probed in one job
SIGMA_C = 1.0e6  # Pa


def _clock_columns(columns):
    """Columns that measure the job's own wall clock (s), not the physics."""
    return [c for c in columns if c in ("wall_s", "hold_s", "settle_s") or (c.startswith("probe_") and c.endswith("_s"))]


@pytest.fixture(scope="module")
def job(tmp_path_factory, eglin):
    from dem.confine import confine
    from dem.engine import mass_scaling
    from dem.material import sample_grains
    from dem.partition import partition_state, subdomain_state
    from dem.state import write_state

    tmp = tmp_path_factory.mktemp("partition_resume")
    periodic = scene_copy("periodic_confine")
    grains = sample_grains(eglin, np.random.default_rng(5), N_GRAINS)
    result = confine(grains, eglin, periodic, SIGMA_C, {"youngs_modulus": 2, "friction": 2}, seed=1,
                     workdir=tmp / "w", restart_path=str(tmp / "parent.restart"), progress=lambda m: None)
    state = dict(result.arrays)
    state["density"], _ = mass_scaling(state["radius"], eglin.density, periodic["numerics"]["mass_scaling_quantile"])
    paths = []
    for flat, sub in enumerate(partition_state(state, 2)[:N_SUBDOMAINS]):
        arrays, attrs = subdomain_state(sub, {"k": 2, "sigma_c_Pa": SIGMA_C,
                                              "time_step_s": result.summary["time_step_s"]})
        paths.append(tmp / f"s{flat}.h5")
        write_state(paths[-1], arrays, attrs)
    scenes = [scene_copy("kubc_probe"), scene_copy("subc_probe")]
    for scene in scenes:
        # a small hold budget: a ~30-grain subdomain that does not settle (dem.partition
        # docstring) is given up on after 2e4 steps; its rows are compared like any other
        scene["equilibrium"]["max_steps"] = 20_000
    return {"tmp": tmp, "paths": paths, "scenes": scenes, "study": {"study": "resume", "seed": 7},
            "material": ROOT / "inputs/materials/eglin_sand.yaml"}


def _run(job, name, monkeypatch, kill_after=None):
    """One probe job writing ``<name>.csv``; with kill_after=K it dies right after its K-th commit.
    Returns the subdomains it probed itself (flat indices)."""
    from dem import partition as module
    from dem.run import Ledger

    probed = []
    original_probe, original_put = module.probe_subdomain, Ledger.put

    def probe(path, *args, **kwargs):
        probed.append(path.name)
        return original_probe(path, *args, **kwargs)

    def put(self, piece, value):
        original_put(self, piece, value)
        if kill_after is not None and len(self.pieces) == kill_after:
            raise KeyboardInterrupt("killed after a commit")

    monkeypatch.setattr(module, "probe_subdomain", probe)
    monkeypatch.setattr(Ledger, "put", put)
    out = job["tmp"] / f"{name}.csv"
    try:
        module.run_subdomain_probes_rule(job["paths"], job["study"], job["material"], job["scenes"], out,
                                         str(job["tmp"] / f"{name}.log"))
    finally:
        monkeypatch.undo()
    return probed


@pytest.mark.parametrize("kill_after", [1, 2])
def test_killed_job_resumes_with_the_rows_of_the_uninterrupted_one(job, monkeypatch, kill_after):
    reference = job["tmp"] / "reference.csv"
    if not reference.exists():
        assert _run(job, "reference", monkeypatch) == [p.name for p in job["paths"]]
    assert not reference.with_suffix(".work").exists()  # the work folder goes with the output

    name = f"killed{kill_after}"
    out = job["tmp"] / f"{name}.csv"
    with pytest.raises(KeyboardInterrupt):
        _run(job, name, monkeypatch, kill_after)
    assert not out.exists()
    ledger = json.loads((out.with_suffix(".work") / "ledger.json").read_text())
    assert sorted(ledger["pieces"]) == [f"subdomain {s}" for s in range(kill_after)]

    resumed = _run(job, name, monkeypatch)
    # only the subdomains the killed job had not finished are probed again
    assert resumed == [p.name for p in job["paths"][kill_after:]]
    assert not out.with_suffix(".work").exists()
    a, b = pd.read_csv(reference), pd.read_csv(out)
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == 2 * 2 * N_SUBDOMAINS
    clock = _clock_columns(a.columns)
    assert "hold_s" in clock and "wall_s" in clock
    pd.testing.assert_frame_equal(a.drop(columns=clock), b.drop(columns=clock), check_exact=True)
    assert set(a["boundary"]) == {"kubc", "subc"}


def test_a_ledger_of_other_inputs_is_not_taken(job):
    """The ledger key (dem.partition.subdomain_key) changes with a probe scene, a subdomain state
    or the study, so a rerun after any of them changed probes every subdomain again."""
    from dem.partition import subdomain_key

    key = subdomain_key(job["paths"], job["study"], job["material"], job["scenes"])
    assert key == subdomain_key(job["paths"], dict(job["study"]), job["material"], [dict(s) for s in job["scenes"]])
    other = copy.deepcopy(job["scenes"])
    other[1]["numerics"]["probe_strain"] = 2.0e-4
    assert subdomain_key(job["paths"], job["study"], job["material"], other) != key
    assert subdomain_key(job["paths"][:2], job["study"], job["material"], job["scenes"]) != key
    assert subdomain_key(job["paths"], {"study": "resume", "seed": 8}, job["material"], job["scenes"]) != key
