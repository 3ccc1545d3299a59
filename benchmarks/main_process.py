"""The CPU time of the Snakemake main process of a run, its jobs left out.

usage: python benchmarks/main_process.py snakemake --cores 2 [ARGS ...]

Runs the command (its output goes to ``benchmarks/out/main_process.log``), polls the CPU time
(user + system) of that process alone, not of its children, every ``POLL_S`` seconds until it
exits, and appends one row to ``benchmarks/out/main_process.csv``: the command, the main
process's CPU seconds, the run's wall seconds and its exit status.  The jobs' CPU time of the
same run is ``python benchmarks/run_times.py STUDY`` (``cpu_full_s``); the main process's share
is its CPU over the sum of both.  The last poll is at most ``POLL_S`` before the exit, so the
figure is short by at most that much CPU.
"""
from __future__ import annotations

import csv
import subprocess
import sys
import time
from pathlib import Path

import psutil

POLL_S = 0.1
OUT = Path("benchmarks/out")


def main_process_cpu(command: list[str], log: Path) -> dict:
    """Run ``command`` (stdout and stderr to ``log``): its own CPU s, wall s and exit status."""
    log.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with log.open("w") as out:
        child = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT)
        process, cpu = psutil.Process(child.pid), 0.0
        while child.poll() is None:
            try:
                times = process.cpu_times()
                cpu = times.user + times.system
            except psutil.Error:  # exited between poll() and cpu_times()
                pass
            time.sleep(POLL_S)
    return {"command": " ".join(command), "main_cpu_s": round(cpu, 2),
            "wall_s": round(time.perf_counter() - start, 1), "returncode": child.returncode}


def main(argv=None) -> int:
    command = list(sys.argv[1:] if argv is None else argv)
    if not command:
        raise SystemExit(__doc__)
    row = main_process_cpu(command, OUT / "main_process.log")
    table = OUT / "main_process.csv"
    new = not table.exists()
    with table.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)
    print(", ".join(f"{k}={v}" for k, v in row.items()))
    return row["returncode"]


if __name__ == "__main__":
    sys.exit(main())
