# Shared helpers: study validation, naming of results, wildcard constraints.
from dem.config import ConfigError, config_hash, validate, load_config

STUDY_FILE = (list(getattr(workflow, "overwrite_configfiles", None) or []) or [DEFAULT_STUDY])[-1]
try:
    STUDY = validate(dict(config), "study", str(STUDY_FILE))
    MATERIAL = load_config(STUDY["material"], "material")
    SCENES = {name: load_config(path, "scene") for name, path in STUDY["scenes"].items()}
except ConfigError as err:
    sys.stderr.write(f"Invalid input: {err}\n")
    sys.exit(1)

NAME = STUDY["study"]
RESULTS = f"results/{NAME}"
LOGS = f"logs/{NAME}"
BENCH = f"benchmarks/out/{NAME}"
SIZES = STUDY["ensembles"]["sizes"]
REALIZATIONS = list(range(STUDY["ensembles"]["realizations"]))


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


def study_subset(*keys):
    """The study name plus only the keys a rule depends on, for its params: a change to an
    unrelated part of the study must not make Snakemake rerun the rule."""
    return {"study": NAME, **{k: STUDY[k] for k in keys}}


wildcard_constraints:
    n=r"\d+",
    r=r"\d+",
    sigma=r"[0-9.]+MPa",
    boundary="box|periodic",
