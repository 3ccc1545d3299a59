"""The cost model of benchmarks/cost_model.py: its laws, its job keys and its critical path,
on hand-made jobs whose answers are known."""
import math

import pytest

from conftest import benchmark_module


@pytest.fixture(scope="module")
def cost_model():
    return benchmark_module("cost_model")


def job(rule, outputs, inputs=(), tasks=1, threads=1, **wildcards):
    return {"rule": rule, "wildcards": ", ".join(f"{k}={v}" for k, v in wildcards.items()),
            "wildcard": {k: str(v) for k, v in wildcards.items()}, "input": list(inputs), "output": list(outputs),
            "benchmark": None, "threads": threads, "resources": {"tasks": str(tasks)}}


def test_the_law_recovers_start_up_and_stepping_cost(cost_model):
    # jobs that cost 5 s of start-up plus 1e-3 s per n^(4/3): the law gives both back and
    # predicts a grain count it was not fitted at (to least-squares round-off)
    samples = [{"n": n, "core_s": 5.0 + 1e-3 * n ** (4 / 3), "rss_mb": 100.0 + 0.01 * n} for n in (250, 500, 1000, 1000)]
    law = cost_model.fit_law(samples, 4 / 3)
    assert law["c0"] == pytest.approx(5.0, rel=1e-9) and law["k"] == pytest.approx(1e-3, rel=1e-9)
    assert (law["rss_c"], law["rss_d"]) == (pytest.approx(100.0), pytest.approx(0.01))
    estimate = cost_model.job_estimate(job("confine", ["a"], n=100000, tasks=16), law)
    assert estimate["core_s"] == pytest.approx(5.0 + 1e-3 * 1e5 ** (4 / 3), rel=1e-9)
    assert estimate["wall_s"] == pytest.approx(estimate["core_s"] / 16)
    # start-up dominated jobs: a free power law would call this rule almost size-independent
    assert law["b_free"] < 1.0


def test_a_rule_without_grain_counts_costs_its_median_job(cost_model):
    law = cost_model.fit_law([{"n": None, "core_s": c, "rss_mb": 50.0} for c in (1.0, 2.0, 9.0)], 4 / 3)
    assert (law["c0"], law["k"]) == (2.0, 0.0)
    assert cost_model.job_estimate(job("homogenization", ["t"]), law)["core_s"] == 2.0


def test_the_kind_of_a_job_keeps_scene_and_pressure_and_drops_the_copy(cost_model):
    a = job("isotropic_path", ["a"], iso_scene="isotropic_crushing", n=500, r=0)
    b = job("isotropic_path", ["b"], iso_scene="isotropic_crushing", n=1000, r=7)
    c = job("isotropic_path", ["c"], iso_scene="isotropic", n=500, r=0)
    assert cost_model.law_key(a) == cost_model.law_key(b) != cost_model.law_key(c)
    assert cost_model.law_key(job("homogenization", ["t"])) == "homogenization"


def test_the_critical_path_is_the_longest_chain_not_the_most_jobs(cost_model):
    #   source -> long (10 s) ------------------> gather
    #   source -> s1 (1) -> s2 (1) -> s3 (1) ---> gather
    jobs = [job("source", ["src"]), job("long", ["L"], ["src"]), job("s1", ["a"], ["src"]),
            job("s2", ["b"], ["a"]), job("s3", ["c"], ["b"]), job("gather", ["out"], ["L", "c", "not_made_here"])]
    wall = [1.0, 10.0, 1.0, 1.0, 1.0, 2.0]
    length, chain = cost_model.critical_path(jobs, wall)
    assert length == 13.0
    assert [jobs[i]["rule"] for i in chain] == ["source", "long", "gather"]
    wall[2:5] = [4.0, 4.0, 4.0]  # now the three-step chain is longer
    length, chain = cost_model.critical_path(jobs, wall)
    assert (length, [jobs[i]["rule"] for i in chain]) == (15.0, ["source", "s1", "s2", "s3", "gather"])


def test_a_cycle_is_refused(cost_model):
    jobs = [job("a", ["x"], ["y"]), job("b", ["y"], ["x"])]
    with pytest.raises(RuntimeError, match="cycle"):
        cost_model.critical_path(jobs, [1.0, 1.0])


def test_durations_read_in_their_unit(cost_model):
    assert cost_model.duration(30) == "30 s"
    assert cost_model.duration(600) == "10.0 min"
    assert cost_model.duration(3 * 86400) == "3.0 days"
    assert cost_model.duration(math.nan) == "unknown"


def test_a_rule_measured_at_one_grain_count_takes_its_twins_shape_or_an_upper_bound(cost_model):
    # the virgin confinement fitted at two sizes: 2.5 s start-up + 1e-3 n^(4/3)
    fitted = cost_model.fit_law([{"n": n, "core_s": 2.5 + 1e-3 * n ** (4 / 3), "rss_mb": 100.0 + 0.004 * n}
                                 for n in (100, 1000)], 4 / 3)
    # its comminuted twin and a rule without a twin, each measured at 250 grains only
    one_size = [{"n": 250, "core_s": c, "rss_mb": 200.0} for c in (3.0, 4.0, 5.0)]
    laws = {"confine": fitted, "comminuted_confine": cost_model.fit_law(one_size, 4 / 3),
            "partition_periodic_probes": cost_model.fit_law(one_size, 4 / 3)}
    cost_model.pool_single_size(laws)
    twin_at = lambda n: 2.5 + 1e-3 * n ** (4 / 3)  # noqa: E731
    big = 250 * 1000
    comminuted = cost_model.job_estimate(job("comminuted_confine", ["a"], n=big), laws["comminuted_confine"])
    # the twin's law, scaled so that it gives the measured median (4 s) at 250 grains
    assert comminuted["core_s"] == pytest.approx(4.0 / twin_at(250) * twin_at(big))
    assert comminuted["rss_mb"] == pytest.approx(200.0 + 0.004 * big)
    alone = cost_model.job_estimate(job("partition_periodic_probes", ["b"], n=big), laws["partition_periodic_probes"])
    assert alone["core_s"] == pytest.approx(4.0 * 1000 ** (4 / 3))  # all of it scales: an upper bound
