"""The values a run of a study should give, for a user to hold their own run against.

usage: python benchmarks/expected_values.py STUDY [--root DIR] [--markdown]

Reads the tables a finished run of STUDY left in ``<root>/results/<study>/`` and prints, per
confinement and ensemble size, the ensemble mean and standard deviation over the realizations
of: porosity and coordination number of the confined boxes and periodic cells, the SUBC
apparent moduli (secant E, G, K) and the secant bound ratios KUBC/SUBC with their bootstrap
interval.  The realizations of a study are chaotic DEM runs: a rerun on another machine (other
compiler, other summation order under MPI) gives other realizations of the same ensemble, so a
run is in line when its values fall within about two standard deviations of these means (the
spread is that of the realizations, not a numerical tolerance).  The README's table of expected
demo values is this script's ``--markdown`` output on a fresh-clone run, never typed in.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd


def packing_rows(results: Path) -> pd.DataFrame:
    """Porosity and coordination number, mean and s.d. per boundary, confinement and n."""
    t = pd.read_csv(results / "tables/confinement_summary.csv")
    g = t.groupby(["sigma_c_Pa", "n_grains", "boundary"])
    return g.agg(realizations=("porosity", "size"), porosity_mean=("porosity", "mean"),
                 porosity_std=("porosity", "std"), coordination_mean=("coordination_number", "mean"),
                 coordination_std=("coordination_number", "std")).reset_index()


def moduli_rows(results: Path) -> pd.DataFrame:
    """SUBC secant moduli (GPa) and the secant bound ratios with their interval, per confinement and n."""
    m = pd.read_csv(results / "homogenization/moduli.csv")
    m = m[(m.kind == "secant") & (m.boundary == "SUBC")]
    if "kept" in m.columns:
        m = m[m.kept.astype(bool)]
    g = m.groupby(["confinement_Pa", "n"])
    rows = g.agg(**{f"SUBC_{q}_GPa_mean": (q, lambda x: x.mean() / 1e9) for q in ("E", "G", "K")},
                 **{f"SUBC_{q}_GPa_std": (q, lambda x: x.std() / 1e9) for q in ("E", "G", "K")}).reset_index()
    r = pd.read_csv(results / "homogenization/bound_ratios.csv")
    r = r[r.kind == "secant"]
    for q in ("E", "G", "K"):
        part = r[r.modulus == q][["confinement_Pa", "n", "ratio", "ci_low", "ci_high"]].rename(
            columns={"ratio": f"ratio_{q}", "ci_low": f"ratio_{q}_low", "ci_high": f"ratio_{q}_high"})
        rows = rows.merge(part, on=["confinement_Pa", "n"], how="left")
    return rows


def markdown(packing: pd.DataFrame, moduli: pd.DataFrame) -> str:
    lines = ["| σ_c (MPa) | n | boundary | realizations | porosity | coordination number |",
             "|---:|---:|---|---:|---|---|"]
    for r in packing.itertuples():
        lines.append(f"| {r.sigma_c_Pa / 1e6:g} | {r.n_grains} | {r.boundary} | {r.realizations} | "
                     f"{r.porosity_mean:.3f} ± {r.porosity_std:.3f} | "
                     f"{r.coordination_mean:.2f} ± {r.coordination_std:.2f} |")
    lines += ["", "| σ_c (MPa) | n | SUBC E (GPa) | SUBC G (GPa) | SUBC K (GPa) | E ratio | G ratio | K ratio |",
              "|---:|---:|---|---|---|---|---|---|"]
    for r in moduli.itertuples():
        d = r._asdict()
        subc = [f"{d[f'SUBC_{q}_GPa_mean']:.3g} ± {d[f'SUBC_{q}_GPa_std']:.2g}" for q in ("E", "G", "K")]
        ratio = [f"{d[f'ratio_{q}']:.2f} ({d[f'ratio_{q}_low']:.2f}–{d[f'ratio_{q}_high']:.2f})"
                 for q in ("E", "G", "K")]
        lines.append(f"| {r.confinement_Pa / 1e6:g} | {r.n} | " + " | ".join(subc + ratio) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study")
    parser.add_argument("--root", default=".", help="project directory of the run (default: here)")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    results = Path(args.root) / "results" / args.study
    if not (results / "tables/confinement_summary.csv").exists():
        raise SystemExit(f"no results of study {args.study!r} under {results}: run it first")
    packing, moduli = packing_rows(results), moduli_rows(results)
    if args.markdown:
        print(markdown(packing, moduli))
    else:
        with pd.option_context("display.width", 200, "display.max_columns", 30):
            print(packing.to_string(index=False))
            print(moduli.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
