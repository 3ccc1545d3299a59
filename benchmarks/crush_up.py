"""Cost of grain crushing: an isotropic crush-up at several comminution limits d_min, and the
overhead of the crushing effect at a pressure where nothing breaks (issue: crushing).

Crush-up (default): one realization is confined in a periodic cell to 5 MPa, then compressed
with crushing through the given levels (default 20, 50, 100 MPa) once per d_min.  Writes a
CSV: d_min, wall time, steps, grains and crushed-mass fraction at each level, final time step.

Overhead at low pressure (``--overhead``): one realization confined to --overhead-level
(default 1 MPa) runs the path of scene isotropic_crushing at that level (load, unload to the
scene's unload fraction, reload) with the crushing effect and with the same scene without it,
interleaved in one process (repeat k runs the two in the order AB for even k, BA for odd k, so
a drift of the machine's load falls on both alike).  Rows per variant: min and median wall and
CPU seconds of the path, setup seconds, and the deterministic proxy of what crushing adds:
LAMMPS steps (equal in the two variants when crushing replaces nothing: the force field and
time step are the same), breakage checks evaluated, grains that passed the cheap bound and
were decomposed in full, and the seconds spent in the crushing code (the breakage checks,
timed inside the run, so the fraction of the path's time they take does not depend on how
busy the machine is).  A last row gives the ratios with/without.

Comminution-limit rules (``--limit-rules dust unbreakable``): the same realization and seed,
confined to 5 MPa, crushed up through --levels (with --unload-levels) once per rule of
``crushing.limit_rule`` (dem.fragmentation, "Grains at the comminution limit"), with the
scene's health limits.  Rows per rule at the top level: crushed mass fraction, dust mass
fraction (grains at the limit booked as fines), mass-passing d10 / d50 / d90 (the dust counted
at d_min, the upper end of its sizes), the W1 distance of the PSD to the first rule's (% of the
initial mass median, analysis.psd.wasserstein_percent), final volumetric strain, largest
overlap / smaller radius of all health checks, grains, steps and wall time.  A rule whose run
crosses a health limit gets the failing check's values and the field that stopped it.

usage: python benchmarks/crush_up.py [OUT.csv] [--n 1000] [--d-min 0.15e-3 0.10e-3] [--levels 20e6 50e6 100e6]
       python benchmarks/crush_up.py OUT.csv --overhead [--n 1000] [--overhead-level 1e6] [--repeats 7]
       python benchmarks/crush_up.py OUT.csv --limit-rules dust unbreakable [--n 500] [--seed 1]
                                     [--levels 20e6 50e6 100e6] [--unload-levels 20e6 50e6]
"""
import argparse
import copy
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
BINS = {"youngs_modulus": 3, "friction": 3}


def crush_up(material, periodic, crushing, n, d_mins, levels, work) -> pd.DataFrame:
    from dem.confine import confine
    from dem.material import sample_grains
    from dem.paths import PeriodicPath
    grains = sample_grains(material, np.random.default_rng(1), n)
    restart = str(Path(work) / "confined.restart")
    confined = confine(grains, material, periodic, 5e6, BINS, 1, work, restart_path=restart, progress=lambda m: None)
    rows = []
    for d_min in d_mins:
        scene = copy.deepcopy(crushing)
        scene["crushing"]["d_min"] = d_min
        t0 = time.perf_counter()
        with PeriodicPath(restart, scene, material, confined.arrays, seed=1, progress=lambda m: None) as run:
            result = run.isotropic(levels)
        row = {"n_grains": n, "d_min_m": d_min, "wall_time_s": time.perf_counter() - t0,
               "steps": result.summary["steps"], "final_time_step_s": result.history["time_step_s"].iloc[-1]
               if "time_step_s" in result.history else np.nan}
        for snap in result.psd_snapshots:
            if str(snap["stage"]).startswith("load"):
                level = f"{snap['target_pressure_Pa'] / 1e6:g}MPa"
                row[f"grains_{level}"] = len(snap["diameter"])
                row[f"crushed_mass_fraction_{level}"] = snap["crushed_mass_fraction"]
        rows.append(row)
    return pd.DataFrame(rows)


def psd_with_dust(snapshot: dict, d_min: float):
    """(diameters (k,) m, masses (k,) kg) of a PSD snapshot with its dust as one entry at d_min
    (the dust's sizes are below d_min and not resolved; d_min is their upper end)."""
    d, m = np.asarray(snapshot["diameter"], dtype=float), np.asarray(snapshot["mass"], dtype=float)
    dust = float(snapshot.get("dust_mass_kg", 0.0))
    if dust > 0.0:
        d, m = np.append(d, d_min), np.append(m, dust)
    return d, m


def mass_passing_quantile(diameters, masses, q: float) -> float:
    """Smallest diameter (m) with at least the fraction q of the mass at or below it."""
    from analysis.psd import mass_cdf
    ds, cum = mass_cdf(diameters, masses=masses)
    return float(ds[np.searchsorted(cum, q, side="left")])


def limit_rules(material, periodic, crushing, n, seed, rules, levels, unload_levels, work) -> pd.DataFrame:
    """One crush-up per comminution-limit rule on the same confined realization (see the module
    docstring); returns one row per rule."""
    from analysis.psd import mass_median, wasserstein_percent
    from dem.confine import confine
    from dem.health import HealthError
    from dem.material import sample_grains
    from dem.paths import PeriodicPath
    grains = sample_grains(material, np.random.default_rng(seed), n)
    restart = str(Path(work) / "confined.restart")
    confined = confine(grains, material, periodic, 5e6, BINS, seed, work, restart_path=restart,
                       progress=lambda m: None)
    d_min = float(crushing["crushing"]["d_min"])
    reference = mass_median(2.0 * confined.arrays["radius"])
    rows, first = [], None
    for rule in rules:
        scene = copy.deepcopy(crushing)
        scene["crushing"]["limit_rule"] = rule
        t0 = time.perf_counter()
        row = {"limit_rule": rule, "n_grains": n, "seed": seed, "d_min_m": d_min,
               "top_level_Pa": max(levels), "stopped_by": ""}
        with PeriodicPath(restart, scene, material, confined.arrays, seed=seed, progress=lambda m: None) as run:
            try:
                result = run.isotropic(levels, unload_levels)
                summary, history = result.summary, result.history
                row["max_overlap_ratio"] = summary["health_max_overlap_ratio"]
            except HealthError as err:
                summary, history = {}, pd.DataFrame(run.history)
                row["stopped_by"] = f"{err.field} = {err.value:.3g} at step {err.step}"
                row["max_overlap_ratio"] = err.values["overlap_ratio"]
            last = history.iloc[-1]  # the last record (the failing one when a limit stopped the run)
            snap = run.crushing.psd_snapshot("end", max(levels), float(last["mean_stress_Pa"]))
            books = run.crushing.books()
            row.update({"wall_time_s": time.perf_counter() - t0, "steps": run.step,
                        "n_grains_end": len(snap["diameter"]),
                        "crushed_mass_fraction": books["crushed_mass_fraction"],
                        "dust_mass_fraction": books["dust_mass_kg"] / run.crushing.initial_mass,
                        "n_dust": books["n_dust"], "mass_closure": books["mass_closure"],
                        "final_volumetric_strain": float(last["volumetric_strain"]),
                        "final_mean_stress_Pa": float(last["mean_stress_Pa"])})
        d, m = psd_with_dust(snap, d_min)
        for q in (0.1, 0.5, 0.9):
            row[f"d{int(round(100 * q))}_mm"] = 1e3 * mass_passing_quantile(d, m, q)
        if first is None:
            first = (d, m)
        row["w1_to_first_percent"] = wasserstein_percent(d, first[0], reference, masses_a=m, masses_b=first[1])
        rows.append(row)
    return pd.DataFrame(rows)


def _one_run(restart, scene, material, state, level, hold_steps) -> dict:
    """One timed run of ``scene`` at ``level`` (Pa): the isotropic path (load, unload to the
    scene's unload fraction, reload), then a hold of ``hold_steps`` steps at the level, driven as
    the path's stages drive it (a record every record_every steps, a breakage check when due)."""
    from dem.paths import PeriodicPath
    w0 = time.perf_counter()
    path = PeriodicPath(restart, scene, material, state, seed=1, progress=lambda m: None)
    setup = time.perf_counter() - w0
    # time in the crushing code: wall and CPU seconds of the breakage checks and of the
    # crushing books of every history record
    books = {"checks": 0, "check_wall_s": 0.0, "check_cpu_s": 0.0, "books_wall_s": 0.0, "books_cpu_s": 0.0}
    frag = path.crushing
    if frag is not None:
        def timed(fn, key):  # every call the path makes into the crushing code goes through here
            def wrapper(*args):
                w, c = time.perf_counter(), time.process_time()
                out = fn(*args)
                books[f"{key}_wall_s"] += time.perf_counter() - w
                books[f"{key}_cpu_s"] += time.process_time() - c
                books["checks"] += key == "check"
                return out
            return wrapper
        frag.check_and_replace = timed(frag.check_and_replace, "check")
        frag.books = timed(frag.books, "books")
    try:
        w1, c1 = time.perf_counter(), time.process_time()
        result = path.isotropic([level], [level])
        wall, cpu = time.perf_counter() - w1, time.process_time() - c1
        path_books = dict(books)
        w2, c2 = time.perf_counter(), time.process_time()
        every = path.record_every
        for _ in range(hold_steps // every):
            path._run(every)
            if path._crushing_due():
                path._crush()
            path.record("hold")
        hold_wall, hold_cpu = time.perf_counter() - w2, time.process_time() - c2
        natoms = path.engine.natoms
    finally:
        path.close()
    out = {"setup_s": setup, "path_wall_s": wall, "path_cpu_s": cpu, "path_steps": int(result.summary["steps"]),
           "hold_wall_s": hold_wall, "hold_cpu_s": hold_cpu, "hold_steps": hold_steps // every * every}
    for key, value in path_books.items():
        out[f"path_{key}"] = value
        out[f"hold_{key}"] = books[key] - value
    return {**out,
            "n_grains_after": natoms, "grains_checked_in_full": frag.n_checked_total if frag is not None else 0,
            "n_broken": frag.n_broken if frag is not None else 0}


def overhead_at_low_pressure(material, periodic, crushing, n, level, repeats, hold_steps, work) -> pd.DataFrame:
    """The crushing effect's overhead at ``level`` (Pa): interleaved runs with and without it.

    Two workloads per run: ``path`` (the scene's isotropic path at the level; its step count is
    that of a chaotic packing reaching the equilibrium criteria, so it may differ between the
    variants, and its cost is compared per step) and ``hold`` (exactly ``hold_steps`` steps in
    both variants, so its wall times compare directly).
    """
    from dem.confine import confine
    from dem.material import sample_grains
    grains = sample_grains(material, np.random.default_rng(1), n)
    restart = str(Path(work) / "confined.restart")
    confined = confine(grains, material, periodic, level, BINS, 1, work, restart_path=restart, progress=lambda m: None)
    without = copy.deepcopy(crushing)
    without["effects"] = [e for e in crushing["effects"] if e != "crushing"]
    without.pop("crushing", None)
    variants = {"with crushing": crushing, "without crushing": without}
    runs = {name: [] for name in variants}
    _one_run(restart, without, material, confined.arrays, level, 0)  # warm-up: file cache, LAMMPS load
    for k in range(repeats):
        for name in (list(variants) if k % 2 == 0 else list(variants)[::-1]):
            runs[name].append(_one_run(restart, variants[name], material, confined.arrays, level, hold_steps))
    med = statistics.median
    rows = []
    for name, rs in runs.items():
        last = rs[-1]
        for key in ("path_steps", "hold_steps", "path_checks", "hold_checks", "grains_checked_in_full"):
            if len({r[key] for r in rs}) != 1:
                raise RuntimeError(f"{name}: '{key}' differs between repeats {[r[key] for r in rs]}: the runs are "
                                   "not deterministic, and the counts below would not be one number")
        row = {"variant": name, "n_grains": n, "level_Pa": level, "repeats": repeats,
               "n_grains_after": last["n_grains_after"], "n_broken": last["n_broken"],
               "grains_checked_in_full": last["grains_checked_in_full"], "setup_median_s": med(r["setup_s"] for r in rs)}
        for part in ("path", "hold"):
            steps = last[f"{part}_steps"]
            wall = [r[f"{part}_wall_s"] for r in rs]
            cpu = [r[f"{part}_cpu_s"] for r in rs]
            crush_cpu = [r[f"{part}_check_cpu_s"] + r[f"{part}_books_cpu_s"] for r in rs]
            row.update({
                f"{part}_steps": steps, f"{part}_breakage_checks": last[f"{part}_checks"],
                f"{part}_wall_min_s": min(wall), f"{part}_wall_median_s": med(wall),
                f"{part}_cpu_min_s": min(cpu), f"{part}_cpu_median_s": med(cpu),
                f"{part}_cpu_us_per_step_min": 1e6 * min(cpu) / steps,
                f"{part}_cpu_us_per_step_median": 1e6 * med(cpu) / steps,
                f"{part}_check_cpu_us_per_step": 1e6 * med(r[f"{part}_check_cpu_s"] for r in rs) / steps,
                f"{part}_books_cpu_us_per_step": 1e6 * med(r[f"{part}_books_cpu_s"] for r in rs) / steps,
                # CPU time of this process inside and outside the crushing code of the same run:
                # other processes' load does not enter either
                f"{part}_crushing_code_fraction": med(c / t for c, t in zip(crush_cpu, cpu))})
        rows.append(row)
    a, b = rows
    ratio = {"variant": "ratio with/without", "n_grains": n, "level_Pa": level, "repeats": repeats,
             "setup_median_s": a["setup_median_s"] / b["setup_median_s"]}
    for part in ("path", "hold"):
        for key in ("steps", "wall_min_s", "wall_median_s", "cpu_min_s", "cpu_median_s", "cpu_us_per_step_min",
                    "cpu_us_per_step_median"):
            ratio[f"{part}_{key}"] = a[f"{part}_{key}"] / b[f"{part}_{key}"]
        # the deterministic proxy: the with-run minus its crushing code costs per step what the
        # without-run costs, so the per-step ratio is 1 / (1 - f)
        ratio[f"{part}_proxy_ratio"] = 1.0 / (1.0 - a[f"{part}_crushing_code_fraction"])
    rows.append(ratio)
    return pd.DataFrame(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", default="results/benchmarks/crush_up.csv")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--d-min", type=float, nargs="+", default=[0.15e-3, 0.10e-3])
    ap.add_argument("--levels", type=float, nargs="+", default=[20e6, 50e6, 100e6])
    ap.add_argument("--overhead", action="store_true", help="the crushing effect's cost where nothing breaks")
    ap.add_argument("--overhead-level", type=float, default=1.0e6, help="Pa")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--hold-steps", type=int, default=20000, help="steps held at the level after the path")
    ap.add_argument("--limit-rules", nargs="+", choices=["dust", "unbreakable"],
                    help="compare crushing.limit_rule values on one realization")
    ap.add_argument("--unload-levels", type=float, nargs="*", default=[], help="Pa, with --limit-rules")
    ap.add_argument("--seed", type=int, default=1, help="realization and fragment seed, with --limit-rules")
    args = ap.parse_args()

    from dem.config import load_config
    from dem.material import Material
    material = Material.from_yaml(ROOT / "inputs/materials/eglin_sand.yaml")
    periodic = load_config(ROOT / "inputs/scenes/periodic_confine.yaml", "scene")
    crushing = load_config(ROOT / "inputs/scenes/isotropic_crushing.yaml", "scene")
    with tempfile.TemporaryDirectory() as work:
        if args.limit_rules:
            table = limit_rules(material, periodic, crushing, args.n, args.seed, args.limit_rules, args.levels,
                                args.unload_levels, work)
        elif args.overhead:
            table = overhead_at_low_pressure(material, periodic, crushing, args.n, args.overhead_level,
                                             args.repeats, args.hold_steps, work)
        else:
            table = crush_up(material, periodic, crushing, args.n, args.d_min, args.levels, work)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False)
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(table.to_string(index=False))


if __name__ == "__main__":
    main()
