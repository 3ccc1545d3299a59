"""Disk use of a study, estimated from the files a smaller study's run left on disk.

usage: python benchmarks/disk_use.py MEASURED TARGET [--root DIR] [--measured-root DIR] [--markdown]

MEASURED is a study that has run in ``--measured-root`` (default ``--root``; its
``results/<study>/`` and ``logs/<study>/`` are on disk); TARGET is the study to estimate (e.g. ``paper``), whose output files are listed
by Snakemake's ``--summary`` (the DAG is built, nothing runs).

Every file is put into a class by its path with the study name, the sizes (``n<grains>``), the
realizations (``r<i>``), the pressures (``<x>MPa``) and other numbers taken out
(``results/*/confined/box/#MPa/n#/r#.h5``).  Per-grain files (HDF5 states, LAMMPS restarts,
dumps) whose paths name a grain count grow with it (VTK boundary surfaces with its 2/3 power): their bytes per grain are
measured (mean over the measured files of the class) and multiplied by each target file's grain
count; every other class (tables, histories, logs, figures) keeps its measured mean size.  A
rule log brings the files written beside it (LAMMPS's log, per-probe and per-rank logs), counted
with it at their measured bytes per rule log.  Logs and histories grow with the steps a run
takes, which grow with the window at larger n (not with the grain count): that part of the
estimate is a lower bound.  Target classes the measured run has no file of are counted and reported, not
guessed.  Snapshots are what the estimate is made of, so it holds for the same scenes and
output settings (a dump series, ``output.dump_every``, multiplies the dumped files' size by the
number of frames and is not included unless the measured run had it on).
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd

PER_GRAIN = (".h5", ".restart", ".vtk", ".dump", ".data")  # files that hold one record per grain
SURFACE = (".vtk",)  # boundary surfaces: records per boundary grain, which grow as n^(2/3)
GRAINS = re.compile(r"(?:^|/|_)n(\d+)(?=/|\.|_|$)")


def file_class(path: str, study: str) -> str:
    """The class of an output path: study name, grain counts, indices and numbers replaced."""
    p = path.replace(f"/{study}/", "/*/", 1)
    suffix = "".join(Path(p).suffixes[-2:]) if p.endswith(".psd.h5") else Path(p).suffix  # kept: .h5
    stem = p[: len(p) - len(suffix)] if suffix else p
    stem = re.sub(r"\d+(?:\.\d+)?(?:e[+-]?\d+)?MPa", "#MPa", stem)
    return re.sub(r"\d+", "#", stem) + suffix


def grains_of(path: str) -> float | None:
    """The grain count a path names (``n<digits>`` as a path part), or None."""
    m = GRAINS.search(path)
    return int(m.group(1)) if m else None


def size_of(path: Path) -> int:
    """Bytes of a file, or of every file under a directory."""
    if path.is_dir():
        return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
    return path.stat().st_size


def measured_classes(root: Path, study: str) -> pd.DataFrame:
    """Per class of the measured run's files: files, bytes per grain (or per file), grain-scaled."""
    rows = []
    for top in ("results", "logs"):
        base = root / top / study
        for f in base.rglob("*") if base.exists() else []:
            rel = str(f.relative_to(root))
            n = grains_of(rel) if f.is_file() and rel.endswith(PER_GRAIN) else None
            if n is not None and rel.endswith(SURFACE):
                n = n ** (2.0 / 3.0)
            # directories too: some rules write a folder (figures) as their one output
            rows.append({"class": file_class(rel, study), "bytes": size_of(f), "grains": n})
    if not rows:
        raise SystemExit(f"no files under {root}/results/{study}: run the study there first")
    t = pd.DataFrame(rows)
    out = []
    for cls, g in t.groupby("class"):
        scaled = bool(g["grains"].notna().all())
        per = (g["bytes"] / g["grains"]).mean() if scaled else g["bytes"].mean()
        out.append({"class": cls, "files": len(g), "scaled": bool(scaled), "bytes_per_unit": float(per),
                    "bytes": int(g["bytes"].sum())})
    out = pd.DataFrame(out).set_index("class")
    # files a rule log brings along (LAMMPS's own log <log>.lammps, per-probe logs <log>.s<i>.kubc_12,
    # per-rank logs): their bytes per rule log of that class, counted with each target log
    logs = out.index[out.index.str.endswith(".log")]
    out["companion_bytes"] = 0.0
    for cls in logs:
        along = out.index.str.startswith(cls + ".")
        out.loc[cls, "companion_bytes"] = out.loc[along, "bytes"].sum() / out.loc[cls, "files"]
    return out


def target_files(root: Path, study_file: str) -> list[str]:
    """Output files (and log files) of every job of the target study, from ``snakemake --summary``."""
    cmd = [sys.executable, "-m", "snakemake", "--summary", "--cores", "1", "--configfile", study_file]
    out = subprocess.run(cmd, cwd=root, capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(f"snakemake --summary failed:\n{out.stderr[-3000:]}")
    files = {}  # path -> None, in order, each once (a job's log is named on each of its outputs)
    for line in out.stdout.splitlines()[1:]:  # output_file, date, rule, log-file(s), status, plan
        cols = line.split("\t")
        if cols and cols[0].strip():
            files[cols[0].strip()] = None
            if len(cols) > 3 and cols[3].strip() not in ("", "-"):
                files.update((s.strip(), None) for s in cols[3].split(",") if s.strip())
    return list(files)


def estimate(measured: pd.DataFrame, files: list[str], study: str) -> tuple[pd.DataFrame, list[str]]:
    """Estimated bytes per class of the target's files; the classes with no measured file."""
    rows, missing = [], set()
    for path in files:
        cls = file_class(path, study)
        if cls not in measured.index:
            missing.add(cls)
            continue
        m = measured.loc[cls]
        n = grains_of(path)
        if n is not None and path.endswith(SURFACE):
            n = n ** (2.0 / 3.0)
        bytes_ = m.bytes_per_unit * (n if (m.scaled and n) else 1) + m.companion_bytes
        rows.append({"class": cls, "bytes": bytes_})
    t = pd.DataFrame(rows, columns=["class", "bytes"])
    per_class = t.groupby("class").agg(files=("bytes", "size"), bytes=("bytes", "sum")).sort_values(
        "bytes", ascending=False)
    return per_class, sorted(missing)


def human(nbytes: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(nbytes) < 1024 or unit == "TiB":
            return f"{nbytes:.3g} {unit}"
        nbytes /= 1024.0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("measured", help="study that has run in --root")
    parser.add_argument("target", help="study to estimate, e.g. paper")
    parser.add_argument("--root", default=".", help="project directory (default: here)")
    parser.add_argument("--measured-root", default=None, help="project directory of the measured run")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    root = Path(args.root)
    measured = measured_classes(Path(args.measured_root or args.root), args.measured)
    files = target_files(root, f"inputs/studies/{args.target}.yaml")
    per_class, missing = estimate(measured, files, args.target)
    total = per_class["bytes"].sum()
    top = per_class.head(8)
    if args.markdown:
        print(f"| {args.target} study, estimated from the {args.measured} run | {human(total)} "
              f"({len(files)} files; {len(missing)} file classes not measured) |")
        print("\n| file class | files | estimated size |\n|---|---:|---:|")
        for cls, r in top.iterrows():
            print(f"| `{cls}` | {int(r.files)} | {human(r.bytes)} |")
    else:
        print(f"{args.target}: {len(files)} files, estimated {human(total)} from the {args.measured} run")
        for cls, r in top.iterrows():
            print(f"  {human(r.bytes):>10}  {int(r.files):6d}  {cls}")
        if missing:
            print(f"not measured ({len(missing)} classes, not in the estimate):")
            for cls in missing[:20]:
                print(f"  {cls}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
