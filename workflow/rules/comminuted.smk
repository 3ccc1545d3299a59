# Ch. 5 "Comminution due to Grain Fragmentation" (Figs 5.26-5.35, Appendix B): the PSD of the
# crush-up ensembles at a pressure level becomes the size distribution of new ab-initio
# ensembles, which go through the virgin pipeline (box confinement -> SUBC at sigma_c -> KUBC/SUBC
# probes) by the same rules, under results/<study>/comminuted/<level>/; then their moduli and
# bound ratios are set against the virgin ones.  Study block `comminuted` (optional).

COMM = STUDY.get("comminuted")
COMMINUTED_OUTPUTS = []

if COMM:
    require_comminuted_subset("levels_Pa", COMM["levels_Pa"], FS["isotropic_levels_Pa"],
                       "finite_strain.isotropic_levels_Pa (the crush-up levels with a PSD snapshot)")
    require_comminuted_subset("sizes", COMM["sizes"], SIZES, "ensembles.sizes (the virgin ensembles compared with)")
    require_comminuted_subset("confinements_Pa", COMM["confinements_Pa"], STUDY["confinements_Pa"],
                       "confinements_Pa (the virgin confinements compared with)")

    COMM_LEVELS = [pressure_label(p) for p in COMM["levels_Pa"]]
    COMM_PRESSURES = [pressure_label(p) for p in COMM["confinements_Pa"]]
    COMM_REALIZATIONS = list(range(COMM["realizations"]))
    COMMINUTED = f"{RESULTS}/comminuted/{{level}}"

    wildcard_constraints:
        level=r"[0-9.]+MPa",

    rule comminuted_source:
        input:
            # the ensemble PSD: every crush-up run (all finite_strain sizes and realizations)
            psd=expand(f"{RESULTS}/paths/isotropic_crushing/n{{n}}/r{{r}}.psd.h5", n=FS["sizes"], r=FS_REALIZATIONS),
        output:
            f"{COMMINUTED}/source/source_model.h5",
        params:
            study=study_subset("seed", "source", "material"),
            level_Pa=lambda wc: pressure_from_label(wc.level),
        log:
            f"{LOGS}/comminuted/{{level}}/source_model.log",
        benchmark:
            f"{BENCH}/comminuted/{{level}}/source_model.tsv"
        script:
            "../scripts/comminuted_source.py"

    use rule realization as comminuted_realization with:
        input:
            f"{COMMINUTED}/source/source_model.h5",
        output:
            f"{COMMINUTED}/realizations/n{{n}}/r{{r}}.h5",
        log:
            f"{LOGS}/comminuted/{{level}}/realizations/n{{n}}/r{{r}}.log",
        benchmark:
            f"{BENCH}/comminuted/{{level}}/realizations/n{{n}}/r{{r}}.tsv"

    use rule confine as comminuted_confine with:
        input:
            f"{COMMINUTED}/realizations/n{{n}}/r{{r}}.h5",
        output:
            state=f"{COMMINUTED}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.h5",
            restart=f"{COMMINUTED}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.restart",
            summary=f"{COMMINUTED}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.summary.csv",
            history=f"{COMMINUTED}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.history.csv",
        log:
            f"{LOGS}/comminuted/{{level}}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.log",
        benchmark:
            f"{BENCH}/comminuted/{{level}}/confined/{{boundary}}/{{sigma}}/n{{n}}/r{{r}}.tsv"

    use rule subc_confine as comminuted_subc_confine with:
        input:
            state=f"{COMMINUTED}/confined/box/{{sigma}}/n{{n}}/r{{r}}.h5",
            restart=f"{COMMINUTED}/confined/box/{{sigma}}/n{{n}}/r{{r}}.restart",
        output:
            state=f"{COMMINUTED}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.h5",
            restart=f"{COMMINUTED}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.restart",
            history=f"{COMMINUTED}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.history.csv",
            summary=f"{COMMINUTED}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.summary.csv",
            surface=f"{COMMINUTED}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.surface.vtk",
            grains=f"{COMMINUTED}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.grains.dump",
        log:
            f"{LOGS}/comminuted/{{level}}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.log",
        benchmark:
            f"{BENCH}/comminuted/{{level}}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.tsv"

    use rule moduli_probes as comminuted_moduli_probes with:
        input:
            restart=f"{COMMINUTED}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.restart",
            state=f"{COMMINUTED}/micro/subc/{{sigma}}/n{{n}}/r{{r}}.h5",
        output:
            f"{COMMINUTED}/probes/{{sigma}}/n{{n}}/r{{r}}.csv",
        log:
            f"{LOGS}/comminuted/{{level}}/probes/{{sigma}}/n{{n}}/r{{r}}.log",
        benchmark:
            f"{BENCH}/comminuted/{{level}}/probes/{{sigma}}/n{{n}}/r{{r}}.tsv"

    # (level, confinement) pairs: every combination, or with pair_with_levels each level at its own
    # pressure only (the dissertation homogenizes the PSD comminuted at L at the confinement L)
    _COMM_PAIRS = [(level, label, sigma) for level, label in zip(COMM["levels_Pa"], COMM_LEVELS)
                   for conf, sigma in zip(COMM["confinements_Pa"], COMM_PRESSURES)
                   if not COMM["pair_with_levels"] or abs(conf - level) <= 1e-9 * level]
    if not _COMM_PAIRS:
        sys.stderr.write(f"Invalid input: {STUDY_FILE}: field 'comminuted.pair_with_levels': no level of "
                         f"comminuted.levels_Pa is one of comminuted.confinements_Pa\n")
        sys.exit(1)
    _COMM_PROBES = [(level, f"{RESULTS}/comminuted/{label}/probes/{sigma}/n{n}/r{r}.csv")
                    for level, label, sigma in _COMM_PAIRS for n in COMM["sizes"] for r in COMM_REALIZATIONS]

    rule comminuted_homogenization:
        localrule: True  # a gathering rule (Snakefile)
        input:
            virgin=ensemble_paths(f"{RESULTS}/probes/{{sigma}}/n{{n}}/r{{r}}.csv", COMM["sizes"],
                                  sigma=sorted({sigma for _, _, sigma in _COMM_PAIRS})),
            comminuted=[path for _, path in _COMM_PROBES],
        output:
            table=report(f"{RESULTS}/comminuted/comminuted_vs_virgin.csv",
                         caption="../report/comminuted_table.rst", category="Comminuted ensembles"),
            figure=report(f"{RESULTS}/comminuted/comminuted_vs_virgin.png",
                          caption="../report/comminuted_ensembles.rst", category="Comminuted ensembles"),
        params:
            comminuted_levels_Pa=[level for level, _ in _COMM_PROBES],
            seed=STUDY["seed"],
        log:
            f"{LOGS}/comminuted/homogenization.log",
        benchmark:
            f"{BENCH}/comminuted/homogenization.tsv"
        script:
            "../scripts/comminuted_homogenization.py"

    # Figs 5.16-5.25 for the comminuted ensembles: window size and porosity of every box-confined
    # realization (the confinement the SUBC and probes start from), against the virgin ones of the
    # same confinements and sizes
    _COMM_CONFINED = [(level, f"{RESULTS}/comminuted/{label}/confined/box/{sigma}/n{n}/r{r}.summary.csv")
                      for level, label, sigma in _COMM_PAIRS for n in COMM["sizes"] for r in COMM_REALIZATIONS]

    rule comminuted_ensemble_summary:
        localrule: True  # a gathering rule (Snakefile)
        input:
            virgin=ensemble_paths(f"{RESULTS}/confined/box/{{sigma}}/n{{n}}/r{{r}}.summary.csv", COMM["sizes"],
                                  sigma=sorted({sigma for _, _, sigma in _COMM_PAIRS})),
            comminuted=[path for _, path in _COMM_CONFINED],
        output:
            table=f"{RESULTS}/comminuted/confinement_summary.csv",
            statistics=report(f"{RESULTS}/comminuted/window_size_and_porosity.csv",
                              caption="../report/comminuted_window_size_and_porosity.rst",
                              category="Comminuted ensembles"),
            figure=report(f"{RESULTS}/comminuted/window_size_and_porosity.png",
                          caption="../report/comminuted_window_size_and_porosity.rst",
                          category="Comminuted ensembles"),
        params:
            comminuted_levels_Pa=[level for level, _ in _COMM_CONFINED],
        log:
            f"{LOGS}/comminuted/ensemble_summary.log",
        benchmark:
            f"{BENCH}/comminuted/ensemble_summary.tsv"
        script:
            "../scripts/comminuted_ensemble_summary.py"

    COMMINUTED_OUTPUTS = [*rules.comminuted_homogenization.output, *rules.comminuted_ensemble_summary.output]
