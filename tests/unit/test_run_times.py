"""benchmarks/run_times.py: the CPU time of a job from Snakemake's last sample, and the 2-core
schedule its --predict prints, on hand-made jobs whose answers are known."""
import pytest

from conftest import benchmark_module


@pytest.fixture(scope="module")
def run_times():
    return benchmark_module("run_times")


def job(name, inputs=()):
    return {"rule": name, "input": list(inputs), "output": [name]}


def test_the_last_sample_follows_snakemakes_schedule(run_times):
    # samples every 0.5 s from 0 to 15 s, then at 45, 75, ... s (snakemake.benchmark)
    assert run_times.last_sample_s(7.3) == 7.0
    assert run_times.last_sample_s(15.0) == 15.0
    assert run_times.last_sample_s(44.9) == 15.0
    assert run_times.last_sample_s(45.0) == 45.0
    assert run_times.last_sample_s(130.0) == 105.0


def test_a_busy_job_is_booked_to_its_end(run_times):
    # a job at one core for 40 s was sampled at 15 s with 15 CPU s: it used 40
    assert run_times.cpu_to_end(40.0, 15.0) == pytest.approx(40.0)
    # a short job's last sample is its CPU time (within the 0.5 s sampling step)
    assert run_times.cpu_to_end(10.0, 9.0) == pytest.approx(9.0)
    # a job that waited for a core half of the time is extrapolated at its own rate
    assert run_times.cpu_to_end(60.0, 22.5) == pytest.approx(30.0)


def test_the_schedule_waits_for_the_longest_chain(run_times):
    # a -> b -> c (10 s each) and three independent 10 s jobs on 2 cores: 60 s of work and a
    # 30 s chain end at 30 s only if the chain starts first (d and e first: 40 s)
    jobs = [job("d"), job("e"), job("f"), job("a"), job("b", ["a"]), job("c", ["b"])]
    assert run_times.greedy_schedule(jobs, [10.0] * 6, cores=2) == pytest.approx(30.0)
    # one core: the sum
    assert run_times.greedy_schedule(jobs, [10.0] * 6, cores=1) == pytest.approx(60.0)


def test_the_main_process_cpu_leaves_its_children_out(tmp_path):
    # the parent burns 0.3 CPU s and then waits for a child that burns 1 CPU s: the parent's
    # figure holds its own 0.3 s plus its interpreter's start-up (well under 0.5 s), not the
    # child's second (CPU time, not wall: the machine's load does not enter)
    main_process = benchmark_module("main_process")
    burn = "import time\nt = time.process_time()\nwhile time.process_time() - t < {}: pass\n"
    parent = (burn.format(0.3) + "import subprocess, sys\n"
              f"subprocess.run([sys.executable, '-c', {burn.format(1.0)!r}], check=True)\n")
    import sys
    row = main_process.main_process_cpu([sys.executable, "-c", parent], tmp_path / "log")
    assert row["returncode"] == 0
    assert 0.3 <= row["main_cpu_s"] < 0.8
