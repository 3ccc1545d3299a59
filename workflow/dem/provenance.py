"""Provenance attributes carried by every output, and log redirection for rule scripts."""
from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from dem.config import config_hash
from dem.state import git_revision, mpi_rank


def provenance(study: dict, scene: dict | None = None, seed: int | None = None, **extra) -> dict:
    """Attributes: study and scene name, config hash, seed, git revision, plus ``extra``."""
    attrs = {
        "study": study["study"],
        "scene": scene["name"] if scene else "none",
        "config_hash": config_hash({k: v for k, v in study.items() if not k.startswith("_")}),
        "scene_hash": config_hash(scene) if scene else "none",
        "seed": study["seed"] if seed is None else seed,
        "git_revision": git_revision(),
    }
    attrs.update(extra)
    return attrs


@contextlib.contextmanager
def logging_to(path):
    """Send stdout and stderr of a rule script to its log file (line buffered: progress shows live).

    Under MPI, ranks other than 0 write to ``<log>.rank<r>``.
    """
    rank = mpi_rank()
    if rank:
        path = f"{path}.rank{rank}"
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    from dem.rule_inputs import RuleInputError
    stderr = sys.stderr
    with open(path, "w", buffering=1) as fh, contextlib.redirect_stdout(fh), contextlib.redirect_stderr(fh):
        try:
            yield fh
        except RuleInputError as err:
            # a bad input is the user's to fix, not a bug: one line, in the log and on the
            # job's stderr (Snakemake shows it beside the failed job), and exit status 1
            print(f"error: {err}", file=fh)
            print(f"error: {err}", file=stderr, flush=True)
            raise SystemExit(1) from None
        except Exception:
            import traceback
            traceback.print_exc(file=fh)
            raise
