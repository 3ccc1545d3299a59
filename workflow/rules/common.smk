# Shared helpers: study validation, naming of results, wildcard constraints.
import json
import os

from dem.config import ConfigError, config_hash, ensemble_realizations, load_config, load_study_files
from dem.provenance import export_study_record, study_record

# The study is read here, not from Snakemake's `config`: Snakemake reads --configfile with
# PyYAML's YAML 1.1 rules (1e6 is a string there), the project's loader reads it as a number,
# as it does for scenes.  --config overrides go on top, with or without --configfile.
STUDY_FILES = [os.path.relpath(p) if not os.path.relpath(p).startswith("..") else str(p)
               for p in workflow.config_settings.configfiles] or [DEFAULT_STUDY]
STUDY_FILE = STUDY_FILES[-1]  # named in the messages of the stage checks
try:
    STUDY = load_study_files(STUDY_FILES, dict(workflow.config_settings.config))
    MATERIAL = load_config(STUDY["material"], "material")
    SCENES = {name: load_config(path, "scene") for name, path in STUDY["scenes"].items()}
except ConfigError as err:
    sys.stderr.write(f"Invalid input: {err}\n")
    sys.exit(1)
config.clear()
config.update(STUDY)  # `config` is the validated study the DAG is built from
# every job inherits the study files' hashes and the resolved study's hash through the
# environment (dem.provenance), not through params: a study edit reruns only what it changes
export_study_record(study_record(STUDY_FILES, STUDY))

NAME = STUDY["study"]
RESULTS = f"results/{NAME}"
LOGS = f"logs/{NAME}"
BENCH = f"benchmarks/out/{NAME}"
SIZES = STUDY["ensembles"]["sizes"]
# realization indices of each ensemble size (ensembles.realizations: one count or one per size)
REALIZATIONS_OF = {n: list(range(count)) for n, count in ensemble_realizations(STUDY, STUDY_FILE).items()}


def ensemble_paths(pattern, sizes=None, **wildcards):
    """``pattern`` expanded over the ensembles: every value of the other ``wildcards`` (lists, in
    expand's order: the first varies slowest), then every size n of ``sizes`` (default all), then
    its own realizations r; the order of expand(pattern, **wildcards, n=..., r=...) when every
    size has the same count, so gathering rules read their inputs in the same order."""
    import itertools

    names = list(wildcards)
    return [pattern.format(**dict(zip(names, values)), n=n, r=r)
            for values in itertools.product(*wildcards.values())
            for n in (SIZES if sizes is None else sizes) for r in REALIZATIONS_OF[n]]


def pressure_label(pascal):
    """Wildcard text of a confinement: 5.0e6 Pa -> '5MPa'."""
    return f"{pascal / 1e6:g}MPa"


def pressure_from_label(label):
    return float(label[:-3]) * 1e6


PRESSURES = [pressure_label(p) for p in STUDY["confinements_Pa"]]


def mpi_tasks(n):
    """MPI ranks for a LAMMPS run of n grains: the study's mpi.tasks from mpi.min_grains on."""
    mpi = STUDY["mpi"]
    return mpi["tasks"] if n >= mpi["min_grains"] else 1


def as_json(value):
    """A validated scene (or list of scenes) as JSON text for a dem.cli argument (--scene):
    the command reads back exactly the dict the rule holds."""
    return json.dumps(value)


def study_subset(*keys):
    """The study name plus only the keys a job depends on (for its params), so that a change to
    an unrelated part of the study does not make Snakemake run it again."""
    return {"study": NAME, **{k: STUDY[k] for k in keys}}


# Helpers of the stage files (here, as the linter asks: rule files hold rules only).


def accuracy_base_inputs(wildcards):
    """accuracy.smk: the shared start a run of the scene continues (none for a confinement);
    ACC_SCENES and ACC_DIR are defined there."""
    from dem.accuracy import base_kind
    kind = base_kind(ACC_SCENES[wildcards.scene])
    return {} if kind is None else {"restart": f"{ACC_DIR}/base/{kind}.restart", "state": f"{ACC_DIR}/base/{kind}.h5"}


def isotropic_levels(n):
    """finite_strain.smk: the isotropic path's levels for n grains (Pa): all of
    finite_strain.isotropic_levels_Pa, or up to the top level of a comminution size."""
    levels = FS["isotropic_levels_Pa"]
    if n in FS_COMMINUTION:
        top = FS_COMMINUTION[n]["top_level_Pa"]
        return [v for v in levels if v <= top * (1 + 1e-9)]
    return levels


def report_figures(folder, caption, category):
    """Output folder of figures <name>.png, shown in the report with caption and category."""
    return report(directory(folder), patterns=["{name}.png"], caption=caption, category=category)


def phi_label(value):
    """Wildcard text of an internal porosity: 0.1 -> '0.1'."""
    return f"{float(value):g}"


def phi_history(value, n):
    """History CSV of the double-porosity variant phi = value (n grains, r0); phi = 0 is the
    isotropic_crushing run itself."""
    if float(value) == 0.0:
        return f"{RESULTS}/paths/isotropic_crushing/n{n}/r0.history.csv"
    return f"{RESULTS}/paths/internal_porosity/phi{phi_label(value)}/n{n}/r0.history.csv"


def scene_with_internal_porosity(value):
    """The isotropic_crushing scene with crushing.internal_porosity = value."""
    base = SCENES["isotropic_crushing"]
    return {**base, "name": f"{base['name']}-phi{phi_label(value)}",
            "crushing": {**base["crushing"], "internal_porosity": float(value)}}


def require_comminuted_subset(field, values, allowed, where):
    """Every value of comminuted.<field> must be one of the study's <where> (stop otherwise)."""
    missing = [v for v in values if not any(abs(v - a) <= 1e-9 * abs(a) for a in allowed)]
    if missing:
        sys.stderr.write(f"Invalid input: {STUDY_FILE}: field 'comminuted.{field}': {missing} not in {where} "
                         f"{list(allowed)}\n")
        sys.exit(1)


wildcard_constraints:
    n=r"\d+",
    r=r"\d+",
    sigma=r"[0-9.]+MPa",
    boundary="box|periodic",
