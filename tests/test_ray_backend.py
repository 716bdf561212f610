"""The Ray backend of the studies: the same trial logs as the local pool, resuming, errors.

The tiny study runs once on the local pool and once on a local Ray of 2 CPUs that the command
starts and stops itself; the other tests connect with ``--address`` to one local Ray cluster
of 2 CPUs started per module in a process of its own, as they would to a cluster. Tests that
need no Ray (the missing-Ray message, the local backend's refusals) run without it too.
"""

from __future__ import annotations

import itertools
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from threadpoolctl import threadpool_info

from hrc_asp.cli import main
from hrc_asp.errors import ConfigurationError, StudyError
from hrc_asp.experiments.ray_backend import INSTALL_HINT, run_on_ray

STUDY = ["reproduce", "--algorithms", "qlearning,random", "--settings", "deterministic",
         "--seeds", "0-1", "--episodes", "100", "--jobs", "2"]
HRC_STUDY = ["hrc-study", "--seeds", "1", "--robot-steps", "64", "--joint-steps", "64",
             "--episodes", "1"]
# Starts a local Ray, prints its address, and shuts it down when its standard input closes.
_CLUSTER = """
import logging, sys, ray
ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
print(ray.get_runtime_context().gcs_address, flush=True)
sys.stdin.read()
ray.shutdown()
"""


@pytest.fixture(scope="module", autouse=True)
def _cluster_process() -> Iterator[subprocess.Popen[str] | None]:
    """A local Ray cluster with 2 CPUs in a process of its own, started as the module starts,
    so that it boots while the first tests run (None when Ray is not installed)."""
    try:
        import ray
    except ImportError:
        yield None
        return
    # the tasks below are functions of this module, which the workers cannot import
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    process = subprocess.Popen([sys.executable, "-c", _CLUSTER], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True)
    try:
        yield process
    finally:
        process.stdin.close()
        try:
            process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture(scope="module")
def cluster(_cluster_process) -> str:
    """The address of the module's Ray cluster (skips when Ray is not installed)."""
    pytest.importorskip("ray")
    address = _cluster_process.stdout.readline().strip()
    assert address, "the cluster did not start"
    return address


@pytest.fixture(scope="module")
def local_run(tmp_path_factory) -> Path:
    """The tiny study's folder, run on the local process pool (2 workers)."""
    out = tmp_path_factory.mktemp("local")
    assert main([*STUDY, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def ray_run(tmp_path_factory) -> Path:
    """The same study's folder, run on a local Ray of 2 CPUs the command starts itself."""
    pytest.importorskip("ray")
    import ray

    out = tmp_path_factory.mktemp("ray")
    assert main([*STUDY, "--out", str(out), "--backend", "ray"]) == 0
    assert not ray.is_initialized()  # and stopped again
    return out


def logs(out: Path) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted((out / "trials").glob("*.csv"))}


def ran(out: Path) -> int:
    import json

    return json.loads((out / "study.json").read_text())["ran"]


def test_trial_logs_on_ray_equal_the_local_pool_s_byte_for_byte(local_run, ray_run):
    local, remote = logs(local_run), logs(ray_run)
    assert len(local) == 4 and local == remote
    assert ran(ray_run) == 4
    # every trial has its record beside the log
    assert sorted(p.stem for p in (ray_run / "trials").glob("*.json")) == sorted(
        Path(name).stem for name in remote)


def test_a_resumed_study_on_a_cluster_reruns_only_the_missing_trial(tmp_path, ray_run, cluster):
    out = tmp_path / "study"
    shutil.copytree(ray_run, out)
    gone = "random-deterministic-seed01"
    kept = {p: p.stat().st_mtime_ns for p in (out / "trials").iterdir() if p.stem != gone}
    for suffix in (".csv", ".json"):
        (out / "trials" / f"{gone}{suffix}").unlink()
    assert main([*STUDY, "--out", str(out), "--backend", "ray", "--address", cluster]) == 0
    assert ran(out) == 1
    assert logs(out) == logs(ray_run)
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # the others were not rewritten


def test_an_hrc_study_on_ray_writes_the_local_logs_and_policies(tmp_path, cluster):
    local, remote = tmp_path / "local", tmp_path / "ray"
    assert main([*HRC_STUDY, "--out", str(local), "--jobs", "1"]) == 0
    assert main([*HRC_STUDY, "--out", str(remote), "--backend", "ray", "--address",
                 cluster]) == 0
    assert logs(local) == logs(remote) and logs(remote)
    # the policies a trial saves beside its log come back from the worker
    policies = sorted(p.relative_to(local) for p in (local / "policies").rglob("*")
                      if p.is_file())
    assert policies and policies == sorted(p.relative_to(remote)
                                           for p in (remote / "policies").rglob("*")
                                           if p.is_file())


def blas_threads_and_span(seconds: float) -> tuple[list[int], float, float]:
    """Thread counts of the BLAS libraries loaded in this process, and when it slept."""
    start = time.time()
    time.sleep(seconds)
    threads = [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]
    return threads, start, time.time()


def test_ray_tasks_run_one_blas_thread_and_jobs_bound_them_in_flight(cluster):
    # one BLAS thread, as a local pool's worker; one task at a time on a cluster of 2 CPUs
    seen: list[tuple[list[int], float, float]] = []
    assert run_on_ray(blas_threads_and_span, [0.3, 0.3, 0.3], jobs=1, address=cluster,
                      on_done=lambda item, result: seen.append(result)) == 1
    assert len(seen) == 3
    assert all(threads and set(threads) == {1} for threads, _, _ in seen), seen
    spans = sorted((start, end) for _, start, end in seen)
    assert all(end <= start for (_, end), (start, _) in itertools.pairwise(spans))


def _fail(item: int) -> int:
    if item == 1:
        raise StudyError(f"trial {item} failed")
    return item


def test_a_failing_ray_task_raises_its_own_error_here(cluster):
    with pytest.raises(StudyError) as raised:
        run_on_ray(_fail, [0, 1, 2], jobs=2, address=cluster)
    assert str(raised.value) == "trial 1 failed"  # the CLI's one line, as from a local worker


def one_error_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("hrc-asp: error: ")
    return lines[0]


@pytest.mark.parametrize("command", ["reproduce", "hrc-study"])
def test_the_ray_backend_without_ray_names_the_extra(tmp_path, monkeypatch, capsys, command):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails as if not installed
    assert main([command, "--out", str(tmp_path / "x"), "--backend", "ray"]) == 2
    assert INSTALL_HINT in one_error_line(capsys)
    assert not (tmp_path / "x").exists()


def test_an_address_needs_the_ray_backend(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "x"), "--address", "auto"]) == 2
    assert "--backend ray" in one_error_line(capsys)


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_a_bad_address_is_one_line(tmp_path, capsys):
    pytest.importorskip("ray")
    base = ["reproduce", "--out", str(tmp_path / "x"), "--backend", "ray", "--address"]
    assert main([*base, "no-port"]) == 2
    assert "HOST:PORT" in one_error_line(capsys)
    start = time.perf_counter()
    assert main([*base, f"127.0.0.1:{_closed_port()}"]) == 2
    assert "no Ray cluster answers" in one_error_line(capsys)
    assert time.perf_counter() - start < 10
    assert not (tmp_path / "x").exists()


def test_a_local_ray_needs_a_number_of_jobs():
    with pytest.raises(ConfigurationError):
        run_on_ray(_fail, [0], jobs=None)
