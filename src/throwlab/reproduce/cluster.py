"""``throwlab reproduce --ray ADDRESS``: the pipeline's jobs as Ray tasks on a Ray cluster.

Each (configuration, seed) job — train (or resume from its last checkpoint), then its cached
evaluations — is one Ray task holding its declared resources (``cpus_per_job`` CPUs, or one GPU
with ``sim="warp"``); the capacity probes are tasks too. The tasks write into the same ``OUT/``
layout as a run on one machine, so ``OUT`` must be on a filesystem every node mounts (NFS,
Lustre, a cloud bucket mounted with FUSE): a task checks that it sees ``OUT`` before it trains.
Ray retries a task whose worker or node died (``max_retries``); the retried job resumes from the
checkpoints its first attempt left in ``OUT/runs/JOB/``. A job whose evaluations exist is not
submitted at all. When every task has ended, the pipeline runs once on the driver: everything
is cached by then, so it only reads, draws the figures and writes ``REPORT.md`` and ``STATUS.md``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from throwlab.reproduce.pipeline import (
    STUDY_ROOTS,
    _scale,
    job_done,
    reproduce,
    run_capacity,
    run_job,
    write_status,
)
from throwlab.reproduce.plan import CAPACITY_JOINTS, ROBOTS, train_jobs
from throwlab.reproduce.reuse import reuse_study_runs

MAX_RETRIES = 3
"""Attempts after the first of a task whose worker process or node died."""


def _check_shared(out: str) -> None:
    if not Path(out).is_dir():
        import socket

        raise RuntimeError(
            f"{out} is not visible on node {socket.gethostname()}: --ray needs OUT on a filesystem every node mounts"
        )


def _train_task(job, scale_name: str, out: str, sim: str) -> str:
    """On a worker: one job, trained and evaluated into ``OUT`` (its progress in ``OUT/runs/JOB/train.log``)."""
    _check_shared(out)
    run_job(job, _scale(scale_name), Path(out), log=lambda *_: None, sim=sim)
    return job.name


def _capacity_task(robot: str, joints: str, scale_name: str, out: str) -> str:
    _check_shared(out)
    run_capacity(robot, joints, _scale(scale_name), Path(out), log=lambda *_: None)
    return f"capacity-{robot}-{joints}"


def progress_line(done: int, running: int, left: int, elapsed_s: float) -> str:
    """``jobs: D done, R running, L left · M min · ETA E min`` (ETA from the mean time per finished job)."""
    total = done + running + left
    eta = "ETA –" if done == 0 else f"ETA {elapsed_s / done * (total - done) / 60:.1f} min"
    return f"jobs: {done} done, {running} running, {left} left of {total} · {elapsed_s / 60:.1f} min · {eta}"


def reproduce_on_ray(
    scale_name: str,
    out_dir: str | Path,
    address: str,
    *,
    cpus_per_job: float = 1.0,
    sim: str = "cpu",
    log=print,
    progress=None,
) -> Path:
    """Run the pipeline's jobs as tasks on the Ray cluster at ``address`` (``auto``, ``HOST:PORT`` or
    ``ray://HOST:PORT``), then write the report on this machine; returns its path.

    ``progress`` gets the one-line state of the sweep whenever it changes (default: rewritten in
    place on a terminal, a line each otherwise)."""
    try:
        import ray
    except ImportError:
        raise RuntimeError("reproduce --ray needs Ray: pip install 'throwlab[ray]'") from None
    scale = _scale(scale_name)
    if not cpus_per_job > 0:
        raise ValueError(f"cpus_per_job must be > 0, got {cpus_per_job}")
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    progress = progress or _default_progress(log)
    _check_reachable(address)
    try:
        ray.init(address=address, log_to_driver=False, logging_level="ERROR")
    except (ConnectionError, ValueError, RuntimeError) as err:
        raise RuntimeError(f"cannot connect to the Ray cluster at {address!r}: {str(err).splitlines()[0]}") from None
    try:
        resources = {"num_cpus": cpus_per_job, "num_gpus": 1 if sim == "warp" else 0}
        train_task = ray.remote(max_retries=MAX_RETRIES, **resources)(_train_task)
        capacity_task = ray.remote(max_retries=MAX_RETRIES, num_cpus=cpus_per_job)(_capacity_task)
        reuse_study_runs(train_jobs(scale), scale, out, list(STUDY_ROOTS), log=log)
        jobs = [job for job in train_jobs(scale) if not job_done(job, scale, out)]
        log(
            f"reproduce --scale {scale.name} --ray {address}: {len(jobs)} training jobs to run "
            f"({len(train_jobs(scale)) - len(jobs)} done before) on {_cluster_size(ray)} -> {out}"
        )
        pending = {train_task.remote(job, scale_name, str(out), sim): job.name for job in jobs}
        pending |= {
            capacity_task.remote(robot, joints, scale_name, str(out)): f"capacity-{robot}-{joints}"
            for robot in ROBOTS
            for joints in CAPACITY_JOINTS
            if not (out / "evals" / f"capacity-{robot}-{joints}.json").exists()
        }
        slots = _slots(ray, cpus_per_job, gpu=sim == "warp")
        _wait_all(ray, pending, scale_name, out, progress, slots)
    finally:
        ray.shutdown()
    return reproduce(scale_name, out, log=log, sim=sim)


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A one-line error unless ``HOST:PORT`` (or ``ray://HOST:PORT``) accepts a TCP connection within
    ``timeout_s``: ``ray.init`` itself waits on an unreachable head without end. ``auto`` and
    ``local`` are left to Ray."""
    import socket

    host_port = address.removeprefix("ray://")
    if address in ("auto", "local") or ":" not in host_port:
        return
    host, _, port = host_port.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s) as conn:
            # Ray's head (and its client server) speak gRPC, i.e. HTTP/2: a server that does not
            # answer the HTTP/2 preface with a SETTINGS frame is not one, and ray.init would
            # retry it forever.
            conn.settimeout(timeout_s)
            conn.sendall(HTTP2_PREFACE + HTTP2_EMPTY_SETTINGS)
            reply = conn.recv(9)
    except (OSError, ValueError) as err:
        raise RuntimeError(f"cannot connect to the Ray cluster at {address!r}: {err}") from None
    if len(reply) < 4 or reply[3] != HTTP2_SETTINGS_TYPE:
        raise RuntimeError(
            f"cannot connect to the Ray cluster at {address!r}: something listens there, but not a Ray "
            "head (it does not speak gRPC); give the head's address (ray status prints it)"
        )


HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"
"""The client connection preface of HTTP/2 (RFC 9113 §3.4), which gRPC runs on."""
HTTP2_EMPTY_SETTINGS = b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"
"""An empty SETTINGS frame: length 0, type 4, no flags, stream 0."""
HTTP2_SETTINGS_TYPE = 0x04


def _cluster_size(ray) -> str:
    res = ray.cluster_resources()
    nodes = len([n for n in ray.nodes() if n.get("Alive")])
    gpus = f", {res['GPU']:g} GPUs" if res.get("GPU") else ""
    return f"{nodes} nodes ({res.get('CPU', 0):g} CPUs{gpus})"


def _slots(ray, cpus_per_job: float, *, gpu: bool):
    """How many tasks the cluster runs at once now (its live CPUs, or GPUs, over a task's share)."""

    def slots() -> int:
        res = ray.cluster_resources()
        return max(1, int(res.get("GPU", 0)) if gpu else int(res.get("CPU", 0) // cpus_per_job))

    return slots


def _wait_all(ray, tasks: dict, scale_name: str, out: Path, progress, slots) -> None:
    """Wait for every task (``tasks``: reference -> job name); tasks that failed after their retries
    fail the sweep, named, once the others have ended (their results are kept). "Running" is what
    the cluster's live resources can hold of the tasks not yet ended."""
    t0, done, failed, last = time.perf_counter(), 0, [], None
    pending = list(tasks)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1, timeout=2.0)
        for ref in ready:
            try:
                ray.get(ref)
                done += 1
            except Exception as err:  # noqa: BLE001 (a task's error, reported with its job below)
                failed.append(f"{tasks[ref]}: {str(err).strip().splitlines()[-1]}")
        if ready:
            write_status(scale_name, out)
        running = min(len(pending), slots())
        counts = (done + len(failed), running, len(pending) - running)
        if counts != last:
            progress(progress_line(*counts, time.perf_counter() - t0))
            last = counts
    if failed:
        raise RuntimeError(f"{len(failed)} of {len(tasks)} Ray tasks failed after {MAX_RETRIES} retries: {failed[0]}")


def _default_progress(log):
    if log is print and sys.stdout.isatty():
        return lambda line: print(f"\r{line}\033[K", end="", flush=True)
    return log
