"""Killed and resumed runs against the uninterrupted one: a table per kill point and a figure.

usage: python benchmarks/resume_figures.py [--kinds box periodic] [--kills 5] [--grains 150]
                                           [--every-checks 5] [--out benchmarks/out/resume]

For each run kind, one uninterrupted run checkpoints every ``--every-checks`` servo checks
(numerics.checkpoint_seconds set so that dem.run.checkpoint_interval gives that many check
intervals: the step schedule of a production run, only denser); then, for
``--kills`` kill points drawn from a seeded RNG among its checkpoints, a run is killed right
after its K-th checkpoint is on disk (what a SIGKILL anywhere before the next checkpoint leaves
behind) and run again in the same work folder, where it resumes.  Writes
``<out>/resume.csv``: kind, kill point (checkpoint index and step), the steps the resumed
job ran, and the largest difference between resumed and uninterrupted over the whole history
(mean stress, cell volume) and the final state (grain positions of a confinement, m; the sorted
fragment diameters of a crush-up, m); and ``<out>/resume.png``: the
uninterrupted history (line) with every resumed one from its kill step on (markers), the kill
steps marked.  A resume that continues the same trajectory shows zero in every difference
column; granular runs are chaotic, so any change in what a resumed run does (a lost servo
state, another neighbour-list schedule) shows as a different packing within a few thousand
steps.

Kinds: ``box`` and ``periodic`` (dem.confine, an Eglin realization of ``--grains`` at 1 MPa);
``crushing_path`` (dem.paths, an isotropic crush-up to 40 MPa from a periodic cell at 1 MPa,
checkpoints at the level ends and on the step schedule within levels).
"""
from __future__ import annotations

import argparse
import contextlib
import copy
import csv
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "workflow"), str(ROOT)]

OUT = Path("benchmarks/out/resume")
SIGMA_C = 1.0e6  # Pa: the ci confinement


class Killed(Exception):
    """The simulated kill: raised right after the K-th checkpoint is committed."""


@contextlib.contextmanager
def killed_after(kill_after: int | None):
    """Record the step of every checkpoint written inside the block (the list it yields) and,
    with ``kill_after`` = K, raise Killed right after the K-th is on disk: what a SIGKILL
    anywhere before the next checkpoint leaves behind."""
    from dem.run import Checkpoint

    saves, original = [], Checkpoint.save

    def save(self, engine, state):
        original(self, engine, state)
        saves.append(int(state["step"]))
        if kill_after is not None and len(saves) == kill_after:
            raise Killed(kill_after)

    Checkpoint.save = save
    try:
        yield saves
    finally:
        Checkpoint.save = original


def confinement(kind: str, n_grains: int, every_checks: int):
    """A function (workdir, kill_after) -> (history rows, final positions (N,3) m, checkpoint
    steps) running the ``kind`` confinement of one seeded realization."""
    from dem.config import load_config
    from dem.confine import confine
    from dem.material import Material, sample_grains

    material = Material.from_yaml(ROOT / "inputs/materials/eglin_sand.yaml")
    scene = copy.deepcopy(load_config(ROOT / f"inputs/scenes/{kind}_confine.yaml", "scene"))
    numerics = scene["numerics"]
    numerics["checkpoint_seconds"] = every_checks * numerics["check_interval"] * n_grains / numerics["checkpoint_throughput"]
    grains = sample_grains(material, np.random.default_rng(5), n_grains)

    def run(workdir: Path, kill_after: int | None = None):
        with killed_after(kill_after) as saves:
            result = confine(grains, material, scene, SIGMA_C, {"youngs_modulus": 2, "friction": 2},
                             seed=11, workdir=workdir, progress=lambda m: None)
        return result.history, result.arrays["position"], saves

    return run


def crushing_path(n_grains: int, every_checks: int):
    """A function (workdir, kill_after) -> (history rows, final fragment diameters (M,) m,
    checkpoint steps) running an isotropic crush-up (20, 30, 40 MPa, energy audit on) of one
    seeded realization confined in a periodic cell to 1 MPa: grains break and turn to dust
    after the first checkpoints, so a resume must carry strengths, books and the next atom id."""
    from dem.confine import confine
    from dem.config import load_config
    from dem.material import Material, sample_grains
    from dem.paths import PeriodicPath

    material = Material.from_yaml(ROOT / "inputs/materials/eglin_sand.yaml")
    periodic = load_config(ROOT / "inputs/scenes/periodic_confine.yaml", "scene")
    scene = copy.deepcopy(load_config(ROOT / "inputs/scenes/isotropic_crushing.yaml", "scene"))
    scene["crushing"]["d_min"] = 0.2e-3  # fewer, larger fragments: a small, quick run
    numerics = scene["numerics"]
    numerics["checkpoint_seconds"] = every_checks * numerics["check_interval"] * n_grains / numerics["checkpoint_throughput"]
    start = Path(tempfile.mkdtemp(prefix="resume_path_"))
    grains = sample_grains(material, np.random.default_rng(3), n_grains)
    confined = confine(grains, material, periodic, SIGMA_C, {"youngs_modulus": 2, "friction": 2}, seed=1,
                       workdir=start / "w", restart_path=str(start / "confined.restart"), progress=lambda m: None)

    def run(workdir: Path, kill_after: int | None = None):
        with killed_after(kill_after) as saves:
            with PeriodicPath(start / "confined.restart", scene, material, confined.arrays, seed=4,
                              progress=lambda m: None, workdir=workdir, path_inputs={"benchmark": "crush-up"},
                              energy_every=100) as path:
                result = path.isotropic([20.0e6, 30.0e6, 40.0e6], [])
        rows = result.history.to_dict("records")
        return rows, np.sort(np.asarray(result.psd_snapshots[-1]["diameter"])), saves

    return run


KINDS = {"box": lambda n, e: confinement("box", n, e), "periodic": lambda n, e: confinement("periodic", n, e),
         "crushing_path": crushing_path}
COLUMNS = ["kind", "kill_after_checkpoint", "kill_step", "resumed_steps", "history_rows",
           "max_abs_diff_mean_stress_Pa", "max_abs_diff_volume_m3", "max_abs_diff_final"]


def history_array(rows: list[dict], key: str) -> np.ndarray:
    return np.array([float(r[key]) for r in rows])


def measure(kind: str, n_grains: int, kills: int, every_checks: int, work: Path) -> tuple[list[dict], dict]:
    """The table rows of one kind and what its figure needs."""
    run = KINDS[kind](n_grains, every_checks)
    reference, positions, steps = run(work / f"{kind}_reference")
    if len(steps) < 2:
        raise RuntimeError(f"{kind}: only {len(steps)} checkpoints, too few to place kills")
    points = np.random.default_rng(2).choice(np.arange(1, len(steps)), size=min(kills, len(steps) - 1),
                                             replace=False)
    rows, resumed_histories = [], []
    for k in sorted(int(k) for k in points):
        workdir = work / f"{kind}_killed_{k}"
        try:
            run(workdir, kill_after=k)
            raise RuntimeError(f"{kind}: the run ended before its checkpoint {k}")
        except Killed:
            pass
        history, final, _ = run(workdir)
        kill_step = steps[k - 1]
        n = min(len(history), len(reference))
        diff = {key: float(np.max(np.abs(history_array(history[:n], key) - history_array(reference[:n], key))))
                for key in ("mean_stress_Pa", "volume_m3")}
        rows.append({"kind": kind, "kill_after_checkpoint": k, "kill_step": kill_step,
                     "resumed_steps": int(history[-1]["step"]) - kill_step,
                     "history_rows": f"{len(history)}/{len(reference)}",
                     "max_abs_diff_mean_stress_Pa": diff["mean_stress_Pa"],
                     "max_abs_diff_volume_m3": diff["volume_m3"],
                     "max_abs_diff_final": float(np.max(np.abs(final - positions)))
                     if final.shape == positions.shape else float("nan")})
        resumed_histories.append((kill_step, history))
        print(", ".join(f"{c}={rows[-1][c]}" for c in COLUMNS), flush=True)
    return rows, {"reference": reference, "resumed": resumed_histories}


def figure(path: Path, curves: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(curves), figsize=(5 * len(curves), 6), squeeze=False, sharex="col")
    for col, (kind, data) in enumerate(curves.items()):
        ref = data["reference"]
        step = history_array(ref, "step")
        for row, (key, label, scale) in enumerate((("mean_stress_Pa", "mean stress (MPa)", 1e-6),
                                                   ("volume_m3", "cell volume (cm$^3$)", 1e6))):
            ax = axes[row, col]
            ax.plot(step, history_array(ref, key) * scale, "-", color="0.2", lw=1.5, label="uninterrupted")
            for i, (kill_step, hist) in enumerate(data["resumed"]):
                tail = [r for r in hist if int(r["step"]) >= kill_step]
                ax.plot(history_array(tail, "step"), history_array(tail, key) * scale, "o", ms=2.5, alpha=0.6,
                        label="resumed after a kill" if i == 0 else None)
                ax.axvline(kill_step, color="tab:red", lw=0.4, alpha=0.5)
            ax.set_ylabel(label)
            if row == 0:
                ax.set_title(f"{kind.replace('_', ' ')}: {len(data['resumed'])} kills (red lines)")
                ax.legend(fontsize=8)
        axes[1, col].set_xlabel("time step (-)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--kinds", nargs="+", default=list(KINDS), choices=list(KINDS))
    parser.add_argument("--kills", type=int, default=5, help="kill points per kind")
    parser.add_argument("--every-checks", type=int, default=5, help="servo checks between checkpoints")
    parser.add_argument("--grains", type=int, default=150)
    parser.add_argument("--out", default=str(OUT))
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, curves = [], {}
    with tempfile.TemporaryDirectory(prefix="resume_") as tmp:
        for kind in args.kinds:
            kind_rows, curves[kind] = measure(kind, args.grains, args.kills, args.every_checks, Path(tmp))
            rows += kind_rows
    with (out / "resume.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    figure(out / "resume.png", curves)
    worst = {c: max((r[c] for r in rows), default=0.0) for c in COLUMNS if c.startswith("max_abs_diff")}
    print(f"{len(rows)} kills; largest difference resumed - uninterrupted: "
          + ", ".join(f"{c[13:]} {v:g}" for c, v in worst.items()) + f"; {out}/resume.csv, resume.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
