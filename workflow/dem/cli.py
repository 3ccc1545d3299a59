"""Command-line entry points for rules that may run on several MPI ranks.

Snakemake's ``script:`` cannot be started under an MPI launcher, so such rules call
``{resources.mpi} -n {resources.tasks} python -m dem.cli <command> ...`` with every input
as an argument.  Each rank runs the same command; LAMMPS splits the grains across ranks and
only rank 0 writes files.

    python -m dem.cli confine --realization R.h5 --scene-file S.yaml --material-file M.yaml \\
        --sigma-c 5e6 --study demo --seed 1 --bins 3 3 --realization-index 0 \\
        --state out.h5 --restart out.restart --summary out.csv --history out.csv --log out.log

``subc-confine``, ``moduli-probes``, ``path`` (isotropic and CTC paths, with or without
crushing and the energy audit), ``periodic-probes``, ``subdomain-probes`` (partition) and the
accuracy sweep's ``accuracy-base``, ``accuracy-run``, ``accuracy-ensemble`` and
``accuracy-scatter`` take
the inputs and outputs of their rules the same way (``--help`` lists them); a scene the
workflow has already validated (or altered, as the internal-porosity variants are) comes as
JSON text (``--scene``), exactly as the rule holds it.  ``--tasks N`` makes the run stop unless LAMMPS runs on N ranks: a
launcher that does not reach the mpich wheel's MPI starts N serial copies instead.

The study reaches a command as the few values the run uses (``--study`` name, ``--seed``,
``--bins``); the provenance of its outputs (study files, resolved study hash) comes from the
record the workflow exports to its jobs (``dem.provenance.STUDY_RECORD_ENV``).  Run by hand,
``--study-file PATH`` (repeatable, in ``--configfile`` order) gives that record instead;
without either, the outputs say that the study is not known.
"""
from __future__ import annotations

import argparse
import sys


def _export_study_files(args) -> None:
    """With ``--study-file``, make those files the study record of this run (and check that
    they are the study named by ``--study``)."""
    from dem.config import load_study_files
    from dem.provenance import export_study_record, study_record
    study = load_study_files(args.study_file)
    if study["study"] != args.study:
        raise SystemExit(f"error: --study-file {' '.join(args.study_file)}: field 'study' is "
                         f"'{study['study']}', not --study '{args.study}'")
    export_study_record(study_record(args.study_file, study))


def _confine(args) -> None:
    from dem.config import load_config
    from dem.confine import run_confinement_rule
    # the values the run uses; the study's provenance is the process's record (module doc)
    study = {"study": args.study, "seed": args.seed,
             "property_bins": {"youngs_modulus": args.bins[0], "friction": args.bins[1]}}
    scene = load_config(args.scene_file, "scene")
    run_confinement_rule(args.realization, study, args.material_file, scene, args.sigma_c,
                         args.realization_index,
                         {"state": args.state, "restart": args.restart, "summary": args.summary,
                          "history": args.history}, args.log)


def _subc_confine(args) -> None:
    from dem.config import load_config
    from dem.stages import run_subc_confinement_rule
    run_subc_confinement_rule(args.box_state, args.box_restart, {"study": args.study, "seed": args.seed},
                              args.material_file, load_config(args.scene_file, "scene"), args.sigma_c,
                              {"state": args.state, "restart": args.restart, "history": args.history,
                               "summary": args.summary, "surface": args.surface, "grains": args.grains}, args.log)


def _moduli_probes(args) -> None:
    from dem.config import load_config
    from dem.stages import run_moduli_probes_rule
    scenes = [load_config(path, "scene") for path in args.scene_files]
    run_moduli_probes_rule(args.state, args.restart, args.study, args.material_file, scenes, args.sigma_c,
                           args.realization_index, args.output, args.log)


def _path(args) -> None:
    from dem.paths import run_path_rule
    kwargs = {"energy_every": args.energy_every}
    if args.levels is not None:
        kwargs.update(levels_Pa=args.levels, unload_levels_Pa=args.unload or [])
    if args.sigma_c is not None:
        kwargs.update(sigma_c=args.sigma_c, axial_strain=args.axial_strain)
    run_path_rule(args.state, args.restart, {"study": args.study, "seed": args.seed}, args.material_file,
                  args.scene, args.realization_index,
                  {"history": args.history, "summary": args.summary, "psd": args.psd}, args.log, **kwargs)


def _periodic_probes(args) -> None:
    from dem.periodic_probe import run_periodic_probes_rule
    run_periodic_probes_rule(args.state, args.restart, {"study": args.study, "seed": args.seed}, args.material_file,
                             args.scene, args.sigma_c, args.realization_index, args.output, args.log)


def _subdomain_probes(args) -> None:
    from dem.partition import run_subdomain_probes_rule
    run_subdomain_probes_rule(args.states, {"study": args.study, "seed": args.seed}, args.material_file,
                              args.probe_scenes, args.output, args.log)


def _accuracy_base(args) -> None:
    from dem.accuracy import run_accuracy_base_rule
    run_accuracy_base_rule(args.settings, args.material_file, args.scenes, args.kind, args.restart, args.state,
                           args.log)


def _accuracy_run(args) -> None:
    from dem.accuracy import run_accuracy_run_rule
    knob, value = args.knob
    run_accuracy_run_rule(args.settings, args.material_file, args.scene, knob, value, args.base, args.output,
                          args.log, args.probe_scenes)


def _accuracy_ensemble(args) -> None:
    from dem.accuracy import run_accuracy_ensemble_rule
    run_accuracy_ensemble_rule(args.settings, args.material_file, args.scene, args.index, args.output, args.log)


def _accuracy_scatter(args) -> None:
    from dem.accuracy import run_accuracy_scatter_rule
    run_accuracy_scatter_rule(args.settings, args.material_file, args.scenes, args.index, args.output, args.log)


def _json_argument(text: str):
    """A scene (or list of scenes) given as JSON text: the workflow's validated scene, exactly."""
    import json
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(f"not JSON ({err})") from err


def _optional_int(text: str):
    """An integer, or 'None'/'none' for none (a Snakemake param that is None)."""
    return None if text.lower() == "none" else int(text)


def _optional_float(text: str):
    return None if text.lower() == "none" else float(text)


def _replicated(args) -> None:
    import json

    from dem.benchmark import replicated_run_seconds
    from dem.state import mpi_rank
    commands = json.loads(open(args.commands).read())
    n, seconds = replicated_run_seconds(commands, args.replicate, args.steps)
    if mpi_rank() == 0:
        print(json.dumps({"n_grains": n, "steps": args.steps, "wall_time_s": seconds}))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dem.cli", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("confine", help="confine one realization (walls or periodic, as the scene says)")
    for name in ("realization", "scene-file", "material-file", "study", "state", "restart", "summary",
                 "history", "log"):
        c.add_argument(f"--{name}", required=True)
    c.add_argument("--sigma-c", type=float, required=True, help="confinement (Pa)")
    c.add_argument("--seed", type=int, required=True)
    c.add_argument("--bins", type=int, nargs=2, required=True, metavar=("E_BINS", "FRICTION_BINS"))
    c.add_argument("--realization-index", type=int, required=True)
    c.set_defaults(func=_confine)
    b = sub.add_parser("replicated-run", help="time a replicated dense periodic packing (benchmarks)")
    b.add_argument("--commands", required=True, help="JSON list of set-up commands (dem.benchmark.dense_packing)")
    b.add_argument("--replicate", type=int, required=True)
    b.add_argument("--steps", type=int, required=True)
    b.set_defaults(func=_replicated)
    s = sub.add_parser("subc-confine", help="replace the walls of a box-confined realization by SUBC at sigma_c")
    for name in ("box-state", "box-restart", "scene-file", "material-file", "study", "state", "restart", "history",
                 "summary", "surface", "grains", "log"):
        s.add_argument(f"--{name}", required=True)
    s.add_argument("--sigma-c", type=float, required=True, help="confinement (Pa)")
    s.add_argument("--seed", type=int, required=True)
    s.set_defaults(func=_subc_confine)
    m = sub.add_parser("moduli-probes", help="KUBC and SUBC probe sets of one SUBC-confined realization")
    for name in ("state", "restart", "material-file", "study", "output", "log"):
        m.add_argument(f"--{name}", required=True)
    m.add_argument("--scene-files", nargs="+", required=True, help="probe scenes (KUBC, SUBC)")
    m.add_argument("--sigma-c", type=float, required=True, help="confinement (Pa)")
    m.add_argument("--realization-index", type=int, required=True)
    m.set_defaults(func=_moduli_probes)
    pa = sub.add_parser("path", help="a finite-strain path (isotropic or CTC, as the scene says) of a confined cell")
    for name in ("state", "restart", "material-file", "study", "history", "summary", "psd", "log"):
        pa.add_argument(f"--{name}", required=True)
    pa.add_argument("--scene", type=_json_argument, required=True, help="the path scene as JSON")
    pa.add_argument("--seed", type=int, required=True)
    pa.add_argument("--realization-index", type=int, required=True)
    pa.add_argument("--levels", type=float, nargs="+", default=None, help="isotropic: pressure levels (Pa)")
    pa.add_argument("--unload", type=float, nargs="*", default=None, help="isotropic: unload levels (Pa)")
    pa.add_argument("--sigma-c", type=float, default=None, help="CTC: confinement (Pa)")
    pa.add_argument("--axial-strain", type=_optional_float, default=None, help="CTC: axial strain")
    pa.add_argument("--energy-every", type=_optional_int, default=None, help="energy audit interval (steps)")
    pa.set_defaults(func=_path)
    pp = sub.add_parser("periodic-probes", help="strain probes of one confined periodic cell")
    for name in ("state", "restart", "material-file", "study", "output", "log"):
        pp.add_argument(f"--{name}", required=True)
    pp.add_argument("--scene", type=_json_argument, required=True, help="the periodic probe scene as JSON")
    pp.add_argument("--seed", type=int, required=True)
    pp.add_argument("--sigma-c", type=float, required=True, help="confinement (Pa)")
    pp.add_argument("--realization-index", type=int, required=True)
    pp.set_defaults(func=_periodic_probes)
    sp = sub.add_parser("subdomain-probes", help="a batch of partition subdomains held at sigma_c and probed")
    for name in ("material-file", "study", "output", "log"):
        sp.add_argument(f"--{name}", required=True)
    sp.add_argument("--states", nargs="+", required=True, help="subdomain state HDF5 files")
    sp.add_argument("--probe-scenes", type=_json_argument, required=True, help="[KUBC, SUBC] probe scenes as JSON")
    sp.add_argument("--seed", type=int, required=True)
    sp.set_defaults(func=_subdomain_probes)
    accuracy = []
    for name, func, what in (("accuracy-base", _accuracy_base, "the shared start ('subc' or 'crushing') of the sweep"),
                             ("accuracy-run", _accuracy_run, "one knob value (or the default run) of the sweep"),
                             ("accuracy-ensemble", _accuracy_ensemble, "one realization of the ensemble-size sweep"),
                             ("accuracy-scatter", _accuracy_scatter, "the SUBC default run of a scatter realization")):
        a = sub.add_parser(name, help=f"accuracy sweep: {what}")
        a.add_argument("--settings", type=_json_argument, required=True, help="the study's accuracy settings as JSON")
        a.add_argument("--material-file", required=True)
        a.add_argument("--log", required=True)
        a.set_defaults(func=func)
        accuracy.append(a)
    accuracy[0].add_argument("--scenes", type=_json_argument, required=True, help="{'box'} or {'crushing'} scene, JSON")
    accuracy[0].add_argument("--kind", choices=("subc", "crushing"), required=True)
    for name in ("restart", "state"):
        accuracy[0].add_argument(f"--{name}", required=True)
    accuracy[1].add_argument("--scene", type=_json_argument, required=True, help="the swept scene as JSON")
    accuracy[1].add_argument("--knob", type=_json_argument, required=True,
                             help="[knob, value] as JSON ([null, null]: the default run)")
    accuracy[1].add_argument("--probe-scenes", type=_json_argument, required=True,
                             help="{'kubc_probe', 'subc_probe'} scenes as JSON, or null")
    accuracy[1].add_argument("--base", type=_json_argument, required=True,
                             help="[restart, state] of the shared start as JSON, or null")
    accuracy[2].add_argument("--scene", type=_json_argument, required=True, help="the periodic scene as JSON")
    accuracy[3].add_argument("--scenes", type=_json_argument, required=True,
                             help="{'box', 'subc', 'kubc_probe', 'subc_probe'} scenes as JSON")
    for a in accuracy[1:]:
        a.add_argument("--output", required=True)
    for a in accuracy[2:]:
        a.add_argument("--index", type=int, required=True)
    for command in (c, s, m, pa, pp, sp, *accuracy):
        command.add_argument("--tasks", type=int, default=None,
                             help="MPI ranks the job was given; the run stops unless LAMMPS runs on that many")
        command.add_argument("--study-file", action="append", default=None, metavar="PATH",
                             help="study YAML file(s) recorded as the outputs' provenance (repeat in "
                                  "--configfile order); the workflow passes its record in the environment")
    args = parser.parse_args(argv)
    if getattr(args, "study_file", None):
        _export_study_files(args)
    if getattr(args, "tasks", None) is not None:
        import os

        from dem.engine import check_world_size
        from dem.run import TASKS_ENV
        try:
            check_world_size(args.tasks)
        except RuntimeError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        os.environ[TASKS_ENV] = str(args.tasks)  # every dem.run.Run of the job checks its world too
    args.func(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
