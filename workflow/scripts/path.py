"""Rules isotropic_path and ctc_path: a periodic loading path from a confined state."""
from dem.paths import run_path_rule

sm = snakemake  # noqa: F821
p = sm.params
kwargs = ({"sigma_c": p.sigma_c, "axial_strain": p.axial_strain} if sm.rule == "ctc_path"
          else {"levels_Pa": p.levels, "unload_levels_Pa": p.unload})
kwargs["energy_every"] = p.energy_every
run_path_rule(sm.input.state, sm.input.restart, p.study, p.material_path, p.scene, int(sm.wildcards.r),
              dict(sm.output), sm.log[0], **kwargs)
