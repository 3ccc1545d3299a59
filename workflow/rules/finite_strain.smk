# Ch. 5: finite-strain responses of periodic cells, with and without crush-up.
# Isotropic compression with unload-reload (scenes isotropic, isotropic_crushing) and confined
# triaxial compression at each confinement (scenes ctc, ctc_crushing), each starting from the
# periodic state confined at the study's finite_strain.start_confinement_Pa.

FS = STUDY["finite_strain"]
FS_START = pressure_label(FS["start_confinement_Pa"])
FS_REALIZATIONS = list(range(FS["realizations"]))
CTC_PRESSURES = [pressure_label(p) for p in FS["ctc_confinements_Pa"]]
# crush-ups of other sizes for the PSD comparison (Table 5.2), each to its own top level
FS_COMMINUTION = {c["n_grains"]: c for c in FS["comminution_sizes"]}
for _n, _c in FS_COMMINUTION.items():
    if _n in FS["sizes"] or _n not in SIZES:
        sys.stderr.write(f"Invalid input: {STUDY_FILE}: field 'finite_strain.comminution_sizes': n_grains {_n} "
                         f"must be one of ensembles.sizes {SIZES} and not one of finite_strain.sizes {FS['sizes']}\n")
        sys.exit(1)
    if not any(abs(_c["top_level_Pa"] - v) <= 1e-9 * v for v in FS["isotropic_levels_Pa"]):
        sys.stderr.write(f"Invalid input: {STUDY_FILE}: field 'finite_strain.comminution_sizes': top_level_Pa "
                         f"{_c['top_level_Pa']:g} is not one of isotropic_levels_Pa {FS['isotropic_levels_Pa']}\n")
        sys.exit(1)
# The energy audit (dem.paths, energy_every) adds about 80 % to a path's run time, so the study
# chooses which runs carry it: every realization (or the first energy_audit_realizations) of the
# energy_audit_sizes (default: the first size), on all four path scenes, crushing included.
FS_AUDIT_SIZES = FS["energy_audit_sizes"] if FS["energy_audit_sizes"] is not None else [FS["sizes"][0]]
for _n in FS_AUDIT_SIZES:
    if _n not in FS["sizes"]:
        sys.stderr.write(f"Invalid input: {STUDY_FILE}: field 'finite_strain.energy_audit_sizes': {_n} is not one "
                         f"of finite_strain.sizes {FS['sizes']}\n")
        sys.exit(1)
if (FS["energy_audit_realizations"] or 0) > FS["realizations"]:
    sys.stderr.write(f"Invalid input: {STUDY_FILE}: field 'finite_strain.energy_audit_realizations': "
                     f"{FS['energy_audit_realizations']} is more than finite_strain.realizations {FS['realizations']}\n")
    sys.exit(1)
FS_AUDIT_REALIZATIONS = FS_REALIZATIONS[:FS["energy_audit_realizations"] or len(FS_REALIZATIONS)]
FS_AUDITED = [(n, r) for n in FS_AUDIT_SIZES for r in FS_AUDIT_REALIZATIONS]


def audit_every(n, r):
    """energy_every of the path of size n, realization r: the study's interval or None (no audit)."""
    return FS["energy_every"] if (int(n), int(r)) in FS_AUDITED else None


# (n, r) of every isotropic crush-up whose PSD the comminution rule reads
FS_PSD_RUNS = ([(n, r) for n in FS["sizes"] for r in FS_REALIZATIONS]
               + [(n, r) for n, c in FS_COMMINUTION.items() for r in range(c["realizations"])])


wildcard_constraints:
    iso_scene="isotropic|isotropic_crushing",
    ctc_scene="ctc|ctc_crushing",


rule isotropic_path:
    input:
        state=f"{RESULTS}/confined/periodic/{FS_START}/n{{n}}/r{{r}}.h5",
        restart=f"{RESULTS}/confined/periodic/{FS_START}/n{{n}}/r{{r}}.restart",
    output:
        history=f"{RESULTS}/paths/{{iso_scene}}/n{{n}}/r{{r}}.history.csv",
        summary=f"{RESULTS}/paths/{{iso_scene}}/n{{n}}/r{{r}}.summary.csv",
        psd=f"{RESULTS}/paths/{{iso_scene}}/n{{n}}/r{{r}}.psd.h5",
    params:
        study=study_subset("seed"),
        material_path=STUDY["material"],
        scene=lambda wc: as_json(SCENES[wc.iso_scene]),
        levels=lambda wc: isotropic_levels(int(wc.n)),
        unload=lambda wc: [] if int(wc.n) in FS_COMMINUTION else FS["unload_levels_Pa"],
        energy_every=lambda wc: audit_every(wc.n, wc.r),  # the audited runs: FS_AUDITED
    log:
        f"{LOGS}/paths/{{iso_scene}}/n{{n}}/r{{r}}.log",
    benchmark:
        f"{BENCH}/paths/{{iso_scene}}/n{{n}}/r{{r}}.tsv"
    resources:
        mpi="mpiexec",
        tasks=lambda wc: mpi_tasks(int(wc.n)),
    shell:
        "{resources.mpi} -n {resources.tasks} python -m dem.cli path --tasks {resources.tasks}"
        " --state {input.state} --restart {input.restart} --study {params.study[study]} --seed {params.study[seed]}"
        " --material-file {params.material_path} --scene {params.scene:q} --realization-index {wildcards.r}"
        " --levels {params.levels} --unload {params.unload} --energy-every {params.energy_every}"
        " --history {output.history} --summary {output.summary} --psd {output.psd} --log {log}"


rule ctc_path:
    input:
        state=f"{RESULTS}/confined/periodic/{FS_START}/n{{n}}/r{{r}}.h5",
        restart=f"{RESULTS}/confined/periodic/{FS_START}/n{{n}}/r{{r}}.restart",
    output:
        history=f"{RESULTS}/paths/{{ctc_scene}}/{{sigma}}/n{{n}}/r{{r}}.history.csv",
        summary=f"{RESULTS}/paths/{{ctc_scene}}/{{sigma}}/n{{n}}/r{{r}}.summary.csv",
        psd=f"{RESULTS}/paths/{{ctc_scene}}/{{sigma}}/n{{n}}/r{{r}}.psd.h5",
    params:
        study=study_subset("seed"),
        material_path=STUDY["material"],
        scene=lambda wc: as_json(SCENES[wc.ctc_scene]),
        sigma_c=lambda wc: pressure_from_label(wc.sigma),
        axial_strain=FS["axial_strain"],
        # with crushing too: the audit books each replacement (dissipated_crushing_J) on any path
        energy_every=lambda wc: audit_every(wc.n, wc.r),
    log:
        f"{LOGS}/paths/{{ctc_scene}}/{{sigma}}/n{{n}}/r{{r}}.log",
    benchmark:
        f"{BENCH}/paths/{{ctc_scene}}/{{sigma}}/n{{n}}/r{{r}}.tsv"
    resources:
        mpi="mpiexec",
        tasks=lambda wc: mpi_tasks(int(wc.n)),
    shell:
        "{resources.mpi} -n {resources.tasks} python -m dem.cli path --tasks {resources.tasks}"
        " --state {input.state} --restart {input.restart} --study {params.study[study]} --seed {params.study[seed]}"
        " --material-file {params.material_path} --scene {params.scene:q} --realization-index {wildcards.r}"
        " --sigma-c {params.sigma_c} --axial-strain {params.axial_strain} --energy-every {params.energy_every}"
        " --history {output.history} --summary {output.summary} --psd {output.psd} --log {log}"


rule finite_strain_curves:
    localrule: True  # a gathering rule (Snakefile)
    input:
        iso=expand(f"{RESULTS}/paths/{{s}}/n{{n}}/r{{r}}.history.csv", s=["isotropic", "isotropic_crushing"],
                   n=FS["sizes"], r=FS_REALIZATIONS),
        ctc=expand(f"{RESULTS}/paths/{{s}}/{{sigma}}/n{{n}}/r{{r}}.history.csv", s=["ctc", "ctc_crushing"],
                   sigma=CTC_PRESSURES, n=FS["sizes"], r=FS_REALIZATIONS),
    output:
        isotropic=report(f"{RESULTS}/figures/isotropic_paths.png", caption="../report/isotropic_paths.rst",
                         category="Finite strain"),
        ctc=report(f"{RESULTS}/figures/ctc_paths.png", caption="../report/ctc_paths.rst", category="Finite strain"),
    log:
        f"{LOGS}/finite_strain_curves.log",
    benchmark:
        f"{BENCH}/finite_strain_curves.tsv"
    script:
        "../scripts/finite_strain_curves.py"


rule comminution:
    localrule: True  # a gathering rule (Snakefile)
    input:
        psd=[f"{RESULTS}/paths/isotropic_crushing/n{n}/r{r}.psd.h5" for n, r in FS_PSD_RUNS],
        realizations=[f"{RESULTS}/realizations/n{n}/r{r}.h5" for n, r in FS_PSD_RUNS],
    output:
        crushing_table=f"{RESULTS}/tables/crushing_by_pressure.csv",
        wasserstein_table=report(f"{RESULTS}/tables/psd_wasserstein.csv", caption="../report/psd_wasserstein.rst",
                                 category="Crushing"),
        psd_figure=report(f"{RESULTS}/figures/psd_evolution.png", caption="../report/psd_evolution.rst",
                          category="Crushing"),
        crushing_figure=report(f"{RESULTS}/figures/crushed_mass.png", caption="../report/crushed_mass.rst",
                               category="Crushing"),
    params:
        runs=FS_PSD_RUNS,
    log:
        f"{LOGS}/comminution.log",
    benchmark:
        f"{BENCH}/comminution.tsv"
    script:
        "../scripts/comminution.py"


rule crushing_volume_split:
    localrule: True  # a gathering rule (Snakefile)
    input:
        [f"{RESULTS}/paths/isotropic_crushing/n{n}/r{r}.history.csv" for n, r in FS_PSD_RUNS],
    output:
        table=report(f"{RESULTS}/tables/crushing_volume_split.csv", caption="../report/crushing_volume_split.rst",
                     category="Crushing"),
        figure=report(f"{RESULTS}/figures/crushing_volume_split.png",
                      caption="../report/crushing_volume_split.rst", category="Crushing"),
    params:
        runs=FS_PSD_RUNS,
    log:
        f"{LOGS}/crushing_volume_split.log",
    benchmark:
        f"{BENCH}/crushing_volume_split.tsv"
    script:
        "../scripts/crushing_volume_split.py"


CURVES = f"{RESULTS}/curves"


rule isotropic_ensemble_curve:
    localrule: True  # a gathering rule (Snakefile)
    input:
        expand(f"{RESULTS}/paths/{{{{iso_scene}}}}/n{{{{n}}}}/r{{r}}.history.csv", r=FS_REALIZATIONS),
    output:
        mean=f"{CURVES}/{{iso_scene}}_n{{n}}.csv",
        per_realization=f"{CURVES}/{{iso_scene}}_n{{n}}_realizations.csv",
        figure=report(f"{CURVES}/{{iso_scene}}_n{{n}}.png", caption="../report/ensemble_curves.rst",
                      category="Finite strain"),
    log:
        f"{LOGS}/curves/{{iso_scene}}_n{{n}}.log",
    benchmark:
        f"{BENCH}/curves/{{iso_scene}}_n{{n}}.tsv"
    script:
        "../scripts/ensemble_curves.py"


rule ctc_ensemble_curves:
    localrule: True  # a gathering rule (Snakefile)
    input:
        expand(f"{RESULTS}/paths/{{{{ctc_scene}}}}/{{sigma}}/n{{{{n}}}}/r{{r}}.history.csv", sigma=CTC_PRESSURES,
               r=FS_REALIZATIONS),
    output:
        mean=f"{CURVES}/{{ctc_scene}}_n{{n}}.csv",
        per_realization=f"{CURVES}/{{ctc_scene}}_n{{n}}_realizations.csv",
        figure=report(f"{CURVES}/{{ctc_scene}}_n{{n}}.png", caption="../report/ensemble_curves.rst",
                      category="Finite strain"),
    params:
        confinements=[pressure_from_label(s) for s in CTC_PRESSURES],
        realizations=FS_REALIZATIONS,
    log:
        f"{LOGS}/curves/{{ctc_scene}}_n{{n}}.log",
    benchmark:
        f"{BENCH}/curves/{{ctc_scene}}_n{{n}}.tsv"
    script:
        "../scripts/ensemble_curves.py"


rule energy_books:
    localrule: True  # a gathering rule (Snakefile)
    input:  # one audited run (the first of FS_AUDITED) of each path
        isotropic=f"{RESULTS}/paths/isotropic/n{FS_AUDITED[0][0]}/r{FS_AUDITED[0][1]}.history.csv",
        ctc=f"{RESULTS}/paths/ctc/{CTC_PRESSURES[0]}/n{FS_AUDITED[0][0]}/r{FS_AUDITED[0][1]}.history.csv",
        isotropic_crushing=f"{RESULTS}/paths/isotropic_crushing/n{FS_AUDITED[0][0]}/r{FS_AUDITED[0][1]}.history.csv",
    output:
        report(directory(f"{RESULTS}/energy"), patterns=["{path}.png"], caption="../report/energy.rst",
               category="Energy"),
    log:
        f"{LOGS}/energy_books.log",
    benchmark:
        f"{BENCH}/energy_books.tsv"
    script:
        "../scripts/energy_books.py"


# every audited run of every path: (scene, confinement (Pa) or None, n, r) and its history
FS_AUDIT_RUNS = ([((s, None, n, r), f"{RESULTS}/paths/{s}/n{n}/r{r}.history.csv")
                  for s in ("isotropic", "isotropic_crushing") for n, r in FS_AUDITED]
                 + [((s, pressure_from_label(sigma), n, r), f"{RESULTS}/paths/{s}/{sigma}/n{n}/r{r}.history.csv")
                    for s in ("ctc", "ctc_crushing") for sigma in CTC_PRESSURES for n, r in FS_AUDITED])


rule energy_ensemble:
    localrule: True  # a gathering rule (Snakefile)
    input:
        [path for _, path in FS_AUDIT_RUNS],
    output:
        table=report(f"{RESULTS}/tables/energy_books_ensemble.csv", caption="../report/energy_ensemble.rst",
                     category="Energy"),
        figure=report(f"{RESULTS}/figures/energy_books_ensemble.png", caption="../report/energy_ensemble.rst",
                      category="Energy"),
    params:
        runs=[key for key, _ in FS_AUDIT_RUNS],
    log:
        f"{LOGS}/energy_ensemble.log",
    benchmark:
        f"{BENCH}/energy_ensemble.tsv"
    script:
        "../scripts/energy_ensemble.py"


# Double-porosity variants (dissertation Figs 5.37-5.38): the isotropic crushing path of the
# first size, r0, with the scene's crushing.internal_porosity set to each value of
# finite_strain.internal_porosity (dem.fragmentation: fracture releases that pore fraction of
# a grain); 0 is the isotropic_crushing run itself. Audited like that run (audit_every), so
# that the variants differ by the porosity only.
FS_PHI = FS.get("internal_porosity") or []
PHI_SIZE = FS["sizes"][0]
# phi_label, phi_history, scene_with_internal_porosity: workflow/rules/common.smk


rule internal_porosity_path:
    input:
        state=f"{RESULTS}/confined/periodic/{FS_START}/n{{n}}/r{{r}}.h5",
        restart=f"{RESULTS}/confined/periodic/{FS_START}/n{{n}}/r{{r}}.restart",
    output:
        history=f"{RESULTS}/paths/internal_porosity/phi{{phi}}/n{{n}}/r{{r}}.history.csv",
        summary=f"{RESULTS}/paths/internal_porosity/phi{{phi}}/n{{n}}/r{{r}}.summary.csv",
        psd=f"{RESULTS}/paths/internal_porosity/phi{{phi}}/n{{n}}/r{{r}}.psd.h5",
    wildcard_constraints:
        phi=r"0\.\d+",
    params:
        study=study_subset("seed"),
        material_path=STUDY["material"],
        scene=lambda wc: as_json(scene_with_internal_porosity(wc.phi)),
        levels=lambda wc: isotropic_levels(int(wc.n)),
        unload=lambda wc: [] if int(wc.n) in FS_COMMINUTION else FS["unload_levels_Pa"],
        energy_every=lambda wc: audit_every(wc.n, wc.r),
    log:
        f"{LOGS}/paths/internal_porosity/phi{{phi}}/n{{n}}/r{{r}}.log",
    benchmark:
        f"{BENCH}/paths/internal_porosity/phi{{phi}}/n{{n}}/r{{r}}.tsv"
    resources:
        mpi="mpiexec",
        tasks=lambda wc: mpi_tasks(int(wc.n)),
    shell:
        "{resources.mpi} -n {resources.tasks} python -m dem.cli path --tasks {resources.tasks}"
        " --state {input.state} --restart {input.restart} --study {params.study[study]} --seed {params.study[seed]}"
        " --material-file {params.material_path} --scene {params.scene:q} --realization-index {wildcards.r}"
        " --levels {params.levels} --unload {params.unload} --energy-every {params.energy_every}"
        " --history {output.history} --summary {output.summary} --psd {output.psd} --log {log}"


INTERNAL_POROSITY_OUTPUTS = []
if FS_PHI:

    rule internal_porosity_variants:
        localrule: True  # a gathering rule (Snakefile)
        input:
            [phi_history(v, PHI_SIZE) for v in FS_PHI],
        output:
            table=f"{RESULTS}/tables/internal_porosity.csv",
            figure=report(f"{RESULTS}/figures/internal_porosity.png", caption="../report/internal_porosity.rst",
                          category="Crushing"),
        params:
            values=[float(v) for v in FS_PHI],
        log:
            f"{LOGS}/internal_porosity_variants.log",
        benchmark:
            f"{BENCH}/internal_porosity_variants.tsv"
        script:
            "../scripts/internal_porosity_variants.py"

    INTERNAL_POROSITY_OUTPUTS = rules.internal_porosity_variants.output


rule finite_strain:
    input:
        rules.finite_strain_curves.output,
        rules.comminution.output,
        rules.crushing_volume_split.output,
        rules.energy_books.output,
        rules.energy_ensemble.output,
        INTERNAL_POROSITY_OUTPUTS,
        expand(f"{CURVES}/{{s}}_n{{n}}.csv", s=["isotropic", "isotropic_crushing", "ctc", "ctc_crushing"],
               n=FS["sizes"]),
