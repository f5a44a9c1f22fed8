"""``throwlab reproduce --ray``: the smoke scale on a real local Ray cluster (a head and two worker
nodes on this machine), one of which is killed while jobs run."""

from __future__ import annotations

import json
import shutil
import threading

import pytest

from conftest import copy_of
from throwlab.reproduce.cluster import progress_line


def test_the_progress_line_counts_jobs_and_extrapolates_the_mean_job_time():
    # 3 of 10 done in 6 minutes: 2 min a job, 7 left -> 14 min.
    assert progress_line(3, 2, 5, 360.0) == "jobs: 3 done, 2 running, 5 left of 10 · 6.0 min · ETA 14.0 min"
    assert progress_line(0, 2, 8, 30.0).endswith("ETA –")


def test_an_unreachable_cluster_is_a_one_line_error(tmp_path, capsys):
    pytest.importorskip("ray")
    from throwlab.cli import main

    assert main(["reproduce", "--scale", "smoke", "--out", str(tmp_path), "--ray", "127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("throwlab: error: cannot connect to the Ray cluster at '127.0.0.1:1'") and "\n" not in err


# The sweep's jobs left to the cluster (the rest done before, as a resumed sweep finds them):
# one with a heat map and one with the payload evaluation among them, and two capacity probes.
CLUSTER_JOBS = (
    "quadruped_arm-distance3-full-s0",
    "quadruped_arm-general-full-s0",
    "humanoid-distance4-full-s0",
    "humanoid-general-arm-s0",
)
CLUSTER_PROBES = ("capacity-humanoid-full", "capacity-quadruped_arm-arm")


@pytest.mark.slow
def test_reproduce_on_a_local_ray_cluster_finishes_when_a_worker_node_dies(smoke_reproduction, tmp_path):
    pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    from throwlab.reproduce.cluster import reproduce_on_ray

    out = copy_of(smoke_reproduction[0], tmp_path)
    for job in CLUSTER_JOBS:
        shutil.rmtree(out / "runs" / job)
        for kind in ("", "heatmap-", "payload-"):
            (out / "evals" / f"{kind}{job}.json").unlink(missing_ok=True)
    for probe in CLUSTER_PROBES:
        (out / "evals" / f"{probe}.json").unlink()
    # A head that runs no task and two one-CPU worker nodes, all on this machine.
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    workers = [cluster.add_node(num_cpus=1) for _ in range(2)]
    cluster.wait_for_nodes()
    lines: list[str] = []
    killed = threading.Event()

    def kill_a_worker_once_jobs_run() -> None:
        # Mid-way: once the first job has finished and others are running.
        while not killed.is_set():
            if any(line.startswith("jobs: 1 done") or line.startswith("jobs: 2 done") for line in lines):
                cluster.remove_node(workers[0])
                killed.set()
            killed.wait(0.2)

    killer = threading.Thread(target=kill_a_worker_once_jobs_run, daemon=True)
    killer.start()
    try:
        report = reproduce_on_ray("smoke", out, cluster.address, log=lines.append, progress=lines.append)
    finally:
        killed.set()
        cluster.shutdown()
    # The worker died while the sweep had jobs left, and nothing was lost: every job's evaluations,
    # the capacity probes, the report, and a driver pass that trained nothing.
    progress = [line for line in lines if line.startswith("jobs: ")]
    assert any(line.startswith("jobs: 1 done") or line.startswith("jobs: 2 done") for line in progress)
    assert progress[-1].startswith("jobs: 6 done, 0 running, 0 left of 6")
    assert (
        lines[0].startswith("reproduce --scale smoke --ray ") and "4 training jobs to run (16 done before)" in lines[0]
    )
    assert not any(line.startswith("[") and "not retrained" not in line for line in lines)
    assert sum("not retrained" in line for line in lines) == 20
    assert report.exists() and "Partial report" not in report.read_text()
    assert "20 of 20 training runs finished" in (out / "STATUS.md").read_text()
    for job in CLUSTER_JOBS:
        assert json.loads((out / "evals" / f"{job}.json").read_text())["mean"]["episodes"] == 8
        assert (out / "runs" / job / "policy.pt").exists()
    assert (out / "evals" / "heatmap-quadruped_arm-general-full-s0.json").exists()
    assert (out / "evals" / "payload-humanoid-distance4-full-s0.json").exists()
    assert len(list((out / "evals").glob("capacity-*.json"))) == 4


def test_an_address_where_something_else_listens_is_a_one_line_error_in_bounded_time(tmp_path, capsys):
    """Not Ray (an HTTP/1 server): refused at once, where ray.init would retry it forever."""
    pytest.importorskip("ray")
    import socketserver

    from throwlab.cli import main

    class NotRay(socketserver.BaseRequestHandler):
        def handle(self):
            self.request.recv(1024)
            self.request.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")

    with socketserver.TCPServer(("127.0.0.1", 0), NotRay) as server:
        threading.Thread(target=server.serve_forever, daemon=True).start()
        port = server.server_address[1]
        args = ["reproduce", "--scale", "smoke", "--out", str(tmp_path), "--ray", f"127.0.0.1:{port}"]
        assert main(args) == 2
        server.shutdown()
    err = capsys.readouterr().err.strip()
    assert "something listens there, but not a Ray head" in err and "\n" not in err


def test_a_real_ray_head_passes_the_reachability_probe():
    ray = pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    from throwlab.reproduce.cluster import _check_reachable

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    try:
        _check_reachable(cluster.address)
    finally:
        ray.shutdown()
        cluster.shutdown()
