"""The range map's parallel executor (issue 8): a small map on one local worker, on two, and on an external
Dask cluster give the same points, and a dead scheduler is one line. Sized for CI on 2 cores: the small map is
two limit values, two targets each (two chains)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import pytest

import optcycle
from optcycle import parallel
from optcycle.cli import main
from optcycle.ranges import RangeMap, load_range

from helpers import ROOT, NOMINAL, run as _run

SMALL = {"theta": "5:6:1", "limit": "accel=200,400"}
"""The small map: per limit value one chain (the seed 5 deg, then 6 deg)."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_dead_scheduler_is_one_line_and_exit_2(capsys):
    address = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    code, out, err = _run(capsys, ["range", "--theta", "0:1:1", "--scheduler", address])
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and address in err and "no Dask scheduler answers" in err
    assert time.perf_counter() - t0 < parallel.SCHEDULER_TIMEOUT_S + 5


# --- parallel = serial -----------------------------------------------------------------------------------

def _signature(rmap: RangeMap):
    return [(p.limit_value, p.theta_deg, p.kind, p.status, p.spectral_radius) for p in rmap.points]


def _same(a: RangeMap, b: RangeMap):
    sa, sb = _signature(a), _signature(b)
    assert [s[:4] for s in sa] == [s[:4] for s in sb]
    for x, y in zip(sa, sb):
        assert (x[4] is None) == (y[4] is None)
        if x[4] is not None:
            assert abs(x[4] - y[4]) <= 1e-8, (x, y)


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory):
    """The small map through the command line on one local worker process."""
    out = tmp_path_factory.mktemp("range1")
    code = main(["range", str(NOMINAL), "--theta", SMALL["theta"], "--limit", SMALL["limit"], "--workers", "1",
                 "--out", str(out), "--quiet"])
    assert code == 0
    return out, load_range(out / "range.json")


@pytest.mark.slow
def test_small_map_on_one_worker_writes_everything(one_worker):
    out, rmap = one_worker
    assert rmap.run.workers == 1 and rmap.run.chains == 2
    assert [(p.limit_value, p.theta_deg) for p in rmap.points] == [(200.0, 5.0), (200.0, 6.0), (400.0, 5.0),
                                                                   (400.0, 6.0)]
    assert all(p.verified for p in rmap.points), [p.reason for p in rmap.points]
    for f in ("range.json", "range.csv", "range.png", "range_map.png"):
        assert (out / f).is_file()
    for p in rmap.points:
        r = optcycle.load_result(out / p.cycle)
        assert r.problem.limits.accel == p.limit_value and r.verification.passed
        peaks = [c.value for c in r.verification.checks if c.key == "limits.accel"]
        assert p.peak_accel == max(peaks) <= p.limit_value * (1 + 1e-6)
    assert rmap.points[0].start == "cold" and rmap.points[1].start == "warm from theta = 5 deg"


@pytest.mark.slow
def test_small_map_reproduces_the_committed_one(one_worker, paper_map):
    """The small map's chains are the first steps of the committed map's upward chains: the same designs."""
    for p in one_worker[1].points:
        q = next(q for q in paper_map.points_at(p.limit_value) if q.theta_deg == p.theta_deg)
        assert q.status == p.status and abs(q.spectral_radius - p.spectral_radius) <= 1e-8, (p, q)


@pytest.mark.slow
def test_two_local_workers_equal_one(one_worker, tmp_path):
    rmap = optcycle.range_map(NOMINAL, SMALL["theta"], SMALL["limit"], workers=2, out=tmp_path, figures=False)
    _same(one_worker[1], rmap)


@pytest.fixture()
def external_cluster():
    """``dask scheduler`` and two ``dask worker --nthreads 1`` on localhost, torn down afterwards."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT)] + [p for p in
                                                                      [os.environ.get("PYTHONPATH")] if p])}
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen(dask + ["--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        from distributed import Client

        client = None
        for _ in range(60):
            try:
                client = Client(address, timeout=1)
                break
            except OSError:
                time.sleep(0.5)
        assert client is not None, "the test's dask scheduler did not start"
        for _ in range(2):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                           "--nthreads", "1", "--no-dashboard"], env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        client.wait_for_workers(2, timeout=60)
        client.close()
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.slow
def test_external_cluster_equals_one_worker(one_worker, external_cluster, tmp_path):
    rmap = optcycle.range_map(NOMINAL, SMALL["theta"], SMALL["limit"], scheduler=external_cluster, out=tmp_path,
                              figures=False)
    assert rmap.run.scheduler == external_cluster
    _same(one_worker[1], rmap)
