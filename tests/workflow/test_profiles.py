"""The workflow profile profiles/default, which Snakemake loads on every run."""
import yaml
from snakemake.settings.types import MaxJobsPerTimespan

from conftest import ROOT

# Snakemake re-arms a non-daemon timer of one rate-limit timespan after each scheduler pass and
# exits only when the last one fires, so a local run idles up to one timespan after its last
# job (a minute under "6000/1m": profiles/default/profile.yaml).  10 s is under 2 % of the ci
# study's 5-min target.
LONGEST_IDLE_TAIL_S = 10.0


def test_the_rate_limit_lets_a_run_exit_soon_after_its_last_job():
    profile = yaml.safe_load((ROOT / "profiles/default/profile.yaml").read_text())
    limit = MaxJobsPerTimespan.parse_choice(profile["max-jobs-per-timespan"])
    assert limit.timespan <= LONGEST_IDLE_TAIL_S
    # the rate it allows is not below Snakemake's default (100 jobs a second)
    assert limit.max_jobs / limit.timespan >= 100
