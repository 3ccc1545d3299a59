"""Moduli probes killed after a committed piece and run again give the uninterrupted rows bit
for bit (dem.probes.run_probes, dem.periodic_probe.run_periodic_probes with a dem.run.Ledger).

Every probe starts afresh from the settled restart, which the ledger keeps in the work folder;
a resumed job rebuilds the finished probes from the ledger and runs only the rest.  The kill
comes right after the K-th piece is committed, which is what a SIGKILL anywhere before the
next commit leaves behind.  A probe run again from the settled restart follows the same
trajectory as in the uninterrupted job; a restored ProbeResult that lost any field, or SUBC
increments sized from other KUBC moduli, would change the tensors in their last bits.
"""
import math

import numpy as np
import pytest

from conftest import periodic_confined_restart, scene_copy, subc_confined_restart

SIGMA_C = 1.0e6  # Pa
BINS = {"youngs_modulus": 2, "friction": 2}
N_GRAINS = 100
# six probes span the six Voigt components (the least squares needs no more); the isotropic
# probe adds cost, not coverage of the resume
PROBES = ("11", "22", "33", "23", "13", "12")
# pieces: 1 settle, then the KUBC probes (2..7), then the SUBC probes (8..13)
KILL_IN_KUBC, KILL_IN_SUBC = 3, 10


def clock_column(name: str) -> bool:
    """Columns that time the job's own wall clock, not the packing."""
    return name in ("wall_s", "settle_s") or (name.startswith("probe_") and name.endswith("_s"))


def _same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def _differences(rows, reference):
    assert len(rows) == len(reference)
    return [(i, c, row[c], ref[c]) for i, (row, ref) in enumerate(zip(rows, reference)) for c in ref
            if not clock_column(c) and not (c in row and _same(row[c], ref[c]))]


def _same_results(results, reference):
    """Every ProbeState array and count of two lists of ProbeResults equal bit for bit."""
    assert [r.name for r in results] == [r.name for r in reference]
    for r, ref in zip(results, reference):
        assert np.array_equal(r.prescribed, ref.prescribed) and r.steps == ref.steps, r.name
        assert (r.n_grains, r.solid_volume) == (ref.n_grains, ref.solid_volume), r.name
        assert sorted(r.health) == sorted(ref.health), r.name
        assert all(_same(r.health[k], ref.health[k]) for k in ref.health), (r.name, r.health, ref.health)
        for s, t in zip(r.states, ref.states):
            for name in ("contact", "love_weber", "applied", "F"):
                assert np.array_equal(getattr(s, name), getattr(t, name), equal_nan=True), (r.name, name)
            assert (s.volume, s.step, s.unbalanced) == (t.volume, t.step, t.unbalanced), r.name


def _killing_puts(monkeypatch, kill_after):
    """Ledger.put that commits, then dies once the ledger holds ``kill_after`` pieces."""
    from dem.run import Ledger
    original = Ledger.put

    def put(self, name, value):
        original(self, name, value)
        if kill_after is not None and len(self.pieces) == kill_after:
            raise KeyboardInterrupt(f"killed after piece {kill_after} ({name})")

    monkeypatch.setattr(Ledger, "put", put)


@pytest.fixture(scope="module")
def confined(tmp_path_factory, eglin):
    """(restart, AtomTypes) of N_GRAINS Eglin grains box-confined, then SUBC-confined at SIGMA_C."""
    return subc_confined_restart(tmp_path_factory.mktemp("probe_resume"), eglin, N_GRAINS, SIGMA_C, BINS, seed=7)


def _scenes():
    # the SUBC scene first: its tolerance (1e-2) settles the state; a 100-grain aggregate under
    # SUBC does not reach the KUBC scene's 5e-3 (rattlers, inputs/scenes/subc_probe.yaml)
    return [scene_copy("subc_probe"), scene_copy("kubc_probe")]


def _probe(confined, eglin, ledger=None):
    from dem.probes import run_probes
    restart, types = confined
    return run_probes(restart, _scenes(), SIGMA_C, eglin.density, progress=lambda m: None, probes=PROBES,
                      types=types, base={"study": "resume"}, ledger=ledger)


def _key(confined, eglin, sigma_c=SIGMA_C, probes=PROBES, scenes=None):
    from dem.probes import probe_fingerprint
    restart, types = confined
    return probe_fingerprint(restart, scenes or _scenes(), sigma_c, eglin.density, probes, types)


@pytest.fixture(scope="module")
def resumed(confined, eglin, tmp_path_factory):
    """The uninterrupted probe set and one job killed inside KUBC, run again and killed inside
    SUBC, then run to its end (the ledger's work folder is kept)."""
    from dem.run import Ledger
    work = tmp_path_factory.mktemp("ledger") / "probes.work"
    reference = _probe(confined, eglin)
    key = _key(confined, eglin)
    committed = []
    with pytest.MonkeyPatch.context() as mp:
        for kill in (KILL_IN_KUBC, KILL_IN_SUBC):
            _killing_puts(mp, kill)
            with pytest.raises(KeyboardInterrupt):
                _probe(confined, eglin, Ledger(work, key))
            committed.append(sorted(Ledger(work, key).pieces))
    rows, results = _probe(confined, eglin, Ledger(work, key))
    return {"reference": reference, "rows": rows, "results": results, "committed": committed, "work": work,
            "key": key}


@pytest.mark.slow
def test_each_kill_leaves_the_committed_pieces_and_the_settled_restart(resumed):
    kubc = [f"kubc {p}" for p in PROBES]
    assert resumed["committed"][0] == sorted(["settle"] + kubc[:KILL_IN_KUBC - 1])
    assert resumed["committed"][1] == sorted(["settle"] + kubc + [f"subc {p}" for p in PROBES[:KILL_IN_SUBC - 7]])
    assert (resumed["work"] / "settled.restart").is_file()


@pytest.mark.slow
def test_probes_resumed_inside_kubc_and_inside_subc_give_the_uninterrupted_rows_bit_for_bit(resumed):
    ref_rows, ref_results = resumed["reference"]
    assert _differences(resumed["rows"], ref_rows) == []
    for boundary in ("kubc", "subc"):
        _same_results(resumed["results"][boundary], ref_results[boundary])


@pytest.mark.slow
def test_a_finished_ledger_is_the_whole_job_and_one_of_other_inputs_is_not_used(resumed, confined, eglin,
                                                                               monkeypatch):
    from dem import probes as module
    from dem.run import Ledger

    def no_lammps(*args, **kwargs):
        raise AssertionError("a LAMMPS run started")

    # same inputs: every piece from the ledger, no run at all
    for name in ("settle_confined", "kubc_probe", "subc_probe"):
        monkeypatch.setattr(module, name, no_lammps)
    rows, _ = _probe(confined, eglin, Ledger(resumed["work"], resumed["key"]))
    assert _differences(rows, resumed["reference"][0]) == []
    assert [r["wall_s"] for r in rows] == [r["wall_s"] for r in resumed["rows"]]  # the ledger's own times
    # other inputs: a new key, the ledger ignored, the job starts again from the settle
    other = _key(confined, eglin, sigma_c=1.01 * SIGMA_C)
    assert other != resumed["key"]
    with pytest.raises(AssertionError, match="a LAMMPS run started"):
        _probe(confined, eglin, Ledger(resumed["work"], other))


def test_the_fingerprint_follows_every_input(tmp_path, eglin):
    from dem.engine import AtomTypes
    from dem.probes import probe_fingerprint
    restart = tmp_path / "a.restart"
    restart.write_bytes(b"state a")
    types = AtomTypes(np.array([7e10]), np.array([0.5]), 0.17, 0.5)
    base = dict(source=restart, scenes=_scenes(), sigma_c=SIGMA_C, density=eglin.density, probes=PROBES,
                types=types, moduli=None, settle=True, restart_virial=np.ones(6))
    key = probe_fingerprint(**base)
    assert probe_fingerprint(**base) == key
    other_scene = _scenes()
    other_scene[0]["numerics"]["probe_substeps"] += 1
    other_restart = tmp_path / "b.restart"
    other_restart.write_bytes(b"state b")
    changes = {"source": other_restart, "scenes": other_scene, "sigma_c": 2 * SIGMA_C, "density": 2700.0,
               "probes": PROBES[:-1], "types": AtomTypes(np.array([7e10]), np.array([0.4]), 0.17, 0.5),
               "moduli": {"E": 1e8, "G": 4e7, "K": 7e7}, "settle": False, "restart_virial": 2 * np.ones(6)}
    for name, value in changes.items():
        assert probe_fingerprint(**{**base, name: value}) != key, name
    # the health limits watch a run without changing it: raising one keeps the ledger
    watched = _scenes()
    watched[0]["health"]["max_overlap_ratio"] = 0.9
    assert probe_fingerprint(**{**base, "scenes": watched}) == key


def test_probe_results_survive_the_ledger_exactly():
    from dem.probes import ProbeResult, ProbeState, probe_result_from_json, probe_result_to_json
    rng = np.random.default_rng(3)
    nan = np.full((3, 3), np.nan)
    states = [ProbeState(rng.normal(size=(3, 3)) * 1e6, nan, rng.normal(size=(3, 3)), np.eye(3) + 1e-5 * rng.normal(size=(3, 3)),
                         float(rng.uniform()), int(k * 1000), float(rng.uniform() * 1e-2)) for k in range(3)]
    result = ProbeResult("12", "periodic", states, rng.normal(size=(3, 3)) * 1e-4, 2345, 1.25, 100,
                         float(rng.uniform()), {"health_checks": 4, "health_max_overlap_ratio": 0.013,
                                                "health_max_inertial_number": math.nan})
    import json
    back = probe_result_from_json(json.loads(json.dumps(probe_result_to_json(result))))
    _same_results([back], [result])
    assert (back.name, back.boundary, back.wall_s) == (result.name, result.boundary, result.wall_s)


@pytest.fixture(scope="module")
def periodic_confined(tmp_path_factory, eglin, periodic_scene):
    """(restart, state arrays) of N_GRAINS sampled grains confined in a periodic cell at SIGMA_C."""
    return periodic_confined_restart(tmp_path_factory.mktemp("periodic_resume"), eglin, periodic_scene, N_GRAINS,
                                     SIGMA_C, BINS, seed=9)


def test_periodic_probes_resumed_give_the_uninterrupted_rows_bit_for_bit(periodic_confined, tmp_path, eglin,
                                                                        monkeypatch):
    from dem.periodic_probe import periodic_fingerprint, run_periodic_probes
    from dem.engine import AtomTypes
    from dem.run import Ledger
    restart, state = periodic_confined
    types = AtomTypes.from_state(state, eglin.poisson_ratio, eglin.restitution)
    scene = scene_copy("periodic_probe")

    def probe(ledger=None):
        return run_periodic_probes(restart, scene, SIGMA_C, eglin.density, types, state["radius"],
                                   progress=lambda m: None, probes=PROBES, base={"study": "resume"}, ledger=ledger)

    reference_rows, reference = probe()
    work = tmp_path / "periodic.work"
    key = periodic_fingerprint(restart, scene, SIGMA_C, eglin.density, types, state["radius"], PROBES)
    kill = 4  # the settle and three probes
    _killing_puts(monkeypatch, kill)
    with pytest.raises(KeyboardInterrupt):
        probe(Ledger(work, key))
    monkeypatch.undo()
    assert sorted(Ledger(work, key).pieces) == sorted(["settle"] + [f"periodic {p}" for p in PROBES[:kill - 1]])
    rows, results = probe(Ledger(work, key))
    assert _differences(rows, reference_rows) == []
    _same_results(results, reference)


def _live_run(confined, eglin):
    """A live SUBC run at -SIGMA_C I on the confined restart (as dem.micro_run.subc_confine leaves it)."""
    from dem.probes import restart_start
    restart, types = confined
    return restart_start(restart, scene_copy("subc_probe"), SIGMA_C, eglin.density, progress=lambda m: None,
                         types=types)()


@pytest.mark.slow
def test_probes_of_a_live_run_resume_from_its_state_in_the_work_folder(confined, eglin, tmp_path, monkeypatch):
    from dem.probes import probe_fingerprint, run_probes
    from dem.run import Ledger
    _, types = confined

    def probe(ledger=None):
        with _live_run(confined, eglin) as live:
            key = probe_fingerprint(live, _scenes(), SIGMA_C, eglin.density, PROBES, types)
            return key, run_probes(live, _scenes(), SIGMA_C, eglin.density, progress=lambda m: None, probes=PROBES,
                                   types=types, base={"study": "resume"}, ledger=ledger and ledger(key))

    key, (reference, _) = probe()
    work = tmp_path / "live.work"
    _killing_puts(monkeypatch, KILL_IN_SUBC)
    with pytest.raises(KeyboardInterrupt):
        probe(lambda k: Ledger(work, k))
    monkeypatch.undo()
    assert {"confined.restart", "settled.restart", "ledger.json"} <= {p.name for p in work.iterdir()}
    assert len(Ledger(work, key).pieces) == KILL_IN_SUBC  # a new live run of the same state: the same key
    again, (rows, _) = probe(lambda k: Ledger(work, k))
    assert again == key
    assert _differences(rows, reference) == []


@pytest.mark.slow
def test_the_moduli_probe_rule_resumes_and_removes_its_work_folder(confined, eglin, root, tmp_path, monkeypatch):
    import json

    from dem.state import write_state
    from dem.stages import run_moduli_probes_rule
    restart, types = confined
    with _live_run(confined, eglin) as live:
        virial = live.start_virial  # what the restart was written with, as rule subc_confine records it
    state = tmp_path / "r0.h5"
    write_state(state, {"type_youngs_modulus": types.youngs_modulus, "type_friction": types.friction_coefficient},
                {"contact_virial_J": json.dumps(np.asarray(virial).tolist())})

    def rule(out):
        out.mkdir(exist_ok=True)
        return run_moduli_probes_rule(state, restart, "resume", root / "inputs/materials/eglin_sand.yaml", _scenes(),
                                      SIGMA_C, 0, out / "r0.csv", out / "r0.log")

    reference = rule(tmp_path / "reference")
    _killing_puts(monkeypatch, KILL_IN_SUBC)
    with pytest.raises(KeyboardInterrupt):
        rule(tmp_path / "killed")
    monkeypatch.undo()
    assert (tmp_path / "killed/r0.work/ledger.json").is_file() and not (tmp_path / "killed/r0.csv").exists()
    rows = rule(tmp_path / "killed")
    assert _differences(rows, reference) == []
    assert (tmp_path / "killed/r0.csv").is_file() and not (tmp_path / "killed/r0.work").exists()
    assert not (tmp_path / "reference/r0.work").exists()


@pytest.mark.slow
def test_the_periodic_probe_rule_resumes_and_removes_its_work_folder(periodic_confined, tmp_path, eglin, root,
                                                                     monkeypatch):
    from dem.periodic_probe import run_periodic_probes_rule
    from dem.state import write_state
    restart, arrays = periodic_confined
    state = tmp_path / "cell.h5"
    write_state(state, arrays, {})

    def rule(out):
        out.mkdir(exist_ok=True)
        return run_periodic_probes_rule(state, restart, {"study": "resume"}, root / "inputs/materials/eglin_sand.yaml",
                                        scene_copy("periodic_probe"), SIGMA_C, 0, out / "r0.csv", out / "r0.log")

    reference = rule(tmp_path / "reference")
    kill = 6  # the settle and five of the seven probes
    _killing_puts(monkeypatch, kill)
    with pytest.raises(KeyboardInterrupt):
        rule(tmp_path / "killed")
    monkeypatch.undo()
    assert (tmp_path / "killed/r0.work/settled.restart").is_file() and not (tmp_path / "killed/r0.csv").exists()
    rows = rule(tmp_path / "killed")
    assert _differences(rows, reference) == []
    assert (tmp_path / "killed/r0.csv").is_file() and not (tmp_path / "killed/r0.work").exists()
