"""Benchmark: are the apparent moduli converged in the probes' step count, at each n?

usage: python benchmarks/probe_convergence.py --results results/scaling [--sigma 5MPa] [--sizes 1000]
                                              [--realizations 4] [--factors 0.5 1 2]
                                              [--out benchmarks/out/probe_convergence]

For every SUBC-confined realization of a study's results (``<results>/micro/subc/<sigma>/n<N>/r<R>.
{h5,restart}``, the states the ``moduli_probes`` rule starts from) the state is settled once, as
dem.probes.run_probes settles it (the first probe scene's tolerance), and the full KUBC and SUBC
probe sets are run from it with every step count of the probe scenes scaled by each factor:
``numerics.probe_ramp_steps``, ``probe_hold_steps``, ``probe_ramp_transits`` and
``probe_hold_transits`` (dem.probes.probe_schedule; factor 1 is the workflow's probe, so its rows
are the ``moduli_probes`` rows of the same state).  The equilibrium tolerance is not scaled: each
half still ends in equilibrium, only the loading and the minimum hold are shorter or longer.

Writes ``<out>/runs.csv`` (one row per n, realization, factor, boundary and modulus kind: E, G, K
in Pa, the bound ratios KUBC / SUBC as boundary 'ratio', the probe steps, ramp and hold steps and
the fewest transits of a probe; rewritten after every probe set, so a stopped run keeps what it
finished) and ``<out>/summary.csv``: per n, boundary, kind and modulus, the mean at factor 1, the
realization scatter (sample standard deviation over the realizations at factor 1) and, for each
other factor, the largest change from factor 1 over the realizations (paired: the same state)
and its ratio to the scatter; ``converged`` when every change is below the scatter.
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow"))
sys.path.insert(0, str(ROOT))

from dem.config import load_config  # noqa: E402
from dem.engine import AtomTypes  # noqa: E402
from dem.material import Material  # noqa: E402
from dem.probes import run_probes, settle_confined  # noqa: E402
from dem.state import read_state  # noqa: E402

OUT = Path("benchmarks/out/probe_convergence")
STEP_KEYS = ("probe_ramp_steps", "probe_hold_steps")
TRANSIT_KEYS = ("probe_ramp_transits", "probe_hold_transits")
MODULI = ("E", "G", "K")


def scaled_scene(scene: dict, factor: float) -> dict:
    """``scene`` with the probe's ramp and hold (step counts and transit counts) times ``factor``."""
    out = copy.deepcopy(scene)
    n = out["numerics"]
    for key in STEP_KEYS:
        n[key] = max(1, int(round(factor * n[key])))
    for key in TRANSIT_KEYS:
        n[key] = factor * n[key]
    return out


def probe_sets(restart, h5, scenes, sigma_c, material, factors, work: Path, base: dict, progress) -> list[dict]:
    """Rows of the probe sets of one confined state, one set per factor, from one settled state."""
    state, attrs = read_state(h5)
    types = AtomTypes.from_state(state, material.poisson_ratio, material.restitution)
    virial = json.loads(attrs["contact_virial_J"])
    settled = work / "settled.restart"
    _, settled_virial = settle_confined(restart, scenes[0], sigma_c, material.density, str(settled), progress=progress,
                                        types=types, expected_virial=virial, written_by="rule subc_confine")
    rows = []
    for factor in factors:
        t0 = time.time()
        got, _ = run_probes(str(settled), [scaled_scene(s, factor) for s in scenes], sigma_c, material.density,
                            progress=progress, settle=False, types=types, restart_virial=settled_virial,
                            written_by="the probe settle (dem.probes.settle_confined)",
                            base={**base, "factor": factor})
        by = {(r["boundary"], r["modulus_kind"]): r for r in got}
        for (boundary, kind), r in by.items():
            rows.append({**base, "factor": factor, "boundary": boundary, "modulus_kind": kind,
                         **{m: r[f"{m}_Pa"] for m in MODULI}, "steps": r["steps"], "ramp_steps": r["probe_ramp_steps"],
                         "hold_steps": r["probe_hold_steps"], "transit_time_s": r["transit_time_s"],
                         "min_probe_transits": r["min_probe_transits"], "wall_s": time.time() - t0})
        for kind in ("secant", "tangent"):
            upper, lower = by[("kubc", kind)], by[("subc", kind)]
            rows.append({**base, "factor": factor, "boundary": "ratio", "modulus_kind": kind,
                         **{m: upper[f"{m}_Pa"] / lower[f"{m}_Pa"] for m in MODULI}})
        progress(f"[convergence] {base} factor {factor}: {time.time() - t0:.0f} s")
    return rows


def summary(runs: pd.DataFrame, reference: float = 1.0) -> pd.DataFrame:
    """Per n, boundary, kind and modulus: mean and realization scatter at ``reference``, and the
    largest paired change of every other factor against it (module docstring)."""
    out = []
    for (n, boundary, kind), g in runs.groupby(["n_grains", "boundary", "modulus_kind"]):
        ref = g[g["factor"] == reference].set_index("realization")
        for m in MODULI:
            row = {"n_grains": n, "boundary": boundary, "modulus_kind": kind, "modulus": m,
                   "realizations": len(ref), "mean": ref[m].mean(),
                   "scatter": ref[m].std(ddof=1) if len(ref) > 1 else math.nan}
            converged = True
            for factor, h in g[g["factor"] != reference].groupby("factor"):
                h = h.set_index("realization")
                change = (h[m] - ref[m].reindex(h.index)).abs().max()
                row[f"max_change_x{factor:g}"] = change
                row[f"change_over_scatter_x{factor:g}"] = change / row["scatter"]
                converged &= bool(change < row["scatter"])
            row["converged"] = converged
            out.append(row)
    return pd.DataFrame(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", required=True, help="a study's results folder, e.g. results/scaling")
    ap.add_argument("--sigma", default="5MPa")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000])
    ap.add_argument("--realizations", type=int, default=4, help="at most this many per size")
    ap.add_argument("--factors", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    ap.add_argument("--material", default="inputs/materials/eglin_sand.yaml")
    ap.add_argument("--scenes", nargs=2, default=["inputs/scenes/kubc_probe.yaml", "inputs/scenes/subc_probe.yaml"])
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    if 1.0 not in args.factors:
        ap.error("--factors must include 1 (the workflow's probe, the reference)")
    material = Material.from_yaml(args.material)
    scenes = [load_config(p, "scene") for p in args.scenes]
    sigma_c = float(args.sigma[:-3]) * 1e6
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    quiet = lambda message: None  # noqa: E731
    for n in args.sizes:
        for r in range(args.realizations):
            stem = Path(args.results) / "micro" / "subc" / args.sigma / f"n{n}" / f"r{r}"
            if not stem.with_suffix(".restart").is_file():
                break
            work = args.out / "work" / f"n{n}_r{r}"
            work.mkdir(parents=True, exist_ok=True)
            rows += probe_sets(stem.with_suffix(".restart"), stem.with_suffix(".h5"), scenes, sigma_c, material,
                               args.factors, work, {"n_grains": n, "realization": r}, print)
            pd.DataFrame(rows).to_csv(args.out / "runs.csv", index=False)
    if not rows:
        ap.error(f"no SUBC-confined state under {args.results}/micro/subc/{args.sigma}/n{args.sizes}/")
    table = summary(pd.DataFrame(rows))
    table.to_csv(args.out / "summary.csv", index=False)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(table[table["modulus_kind"] == "secant"].to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
