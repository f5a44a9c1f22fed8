"""Tuning: a tiny Optuna study end to end — 2 workers on SQLite, resume after an interruption, the
report and best preset — and separate worker processes joining and dying on one study, on SQLite
and on a real PostgreSQL server the test starts."""

import dataclasses
import json
import os
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import optuna
import pytest

from throwlab import presets
from throwlab import train as tr
from throwlab.cli import main
from throwlab.tune import (
    TuneCfg,
    compare,
    compare_markdown,
    default_params,
    objective_value,
    params_digest,
    report,
    study_cfg,
    trial_cfg,
    tune,
    write_best_preset,
)


def tiny(tmp_path, **kw) -> TuneCfg:
    base = dict(
        preset="quadruped_arm-distance-full",
        study="tiny",
        trials=3,
        workers=2,
        iterations=2,
        num_envs=16,
        eval_episodes=4,
        out_dir=str(tmp_path),
        tiny_network=True,
    )
    return TuneCfg(**{**base, **kw})


def _finished(study):
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return [t for t in study.get_trials() if t.state in states]


def test_default_params_are_the_presets_own():
    q = default_params("quadruped_arm-distance-full")  # λ = (1, 0.1, 0): scale 1.1, stability share 1/11
    assert q["reward_scale"] == pytest.approx(1.1) and q["stability_reward_share"] == pytest.approx(1 / 11)
    assert q["roll_reward_share"] == 0.0 and q["observe_displacement"] and not q["observe_body_roll"]
    # The paper's tuned humanoid weights λ = 2.54 · (0.81, 0.02, 0.17), with the CPU presets' stability
    # weight 0.5 instead of 0.0508: λ = (2.0574, 0.5, 0.4318), scale 2.9892.
    expected = (2.9892, 0.5 / 2.9892, 0.4318 / 2.9892)
    for preset in ("humanoid-distance-full", "humanoid-general-full"):
        h = default_params(preset)
        assert (h["reward_scale"], h["stability_reward_share"], h["roll_reward_share"]) == pytest.approx(expected)


def test_objective_and_trial_config_at_hand_computed_points(tmp_path):
    assert objective_value(0.5, 0.9) == pytest.approx(1.25)
    assert objective_value(0.2, 0.1) == pytest.approx(0.3)
    params = {
        "stability_reward_share": 0.02,
        "stability_threshold": 0.22,
        "accuracy_threshold": 0.51,
        "gru": False,
        "desired_kl": 0.02,
        "roll_reward_share": 0.17,
        "reward_scale": 2.54,
        "value_loss_coef": 0.98,
        "observe_foot_pitch": True,
        "observe_body_roll": False,
        "observe_displacement": True,
        "observe_ball_released": True,
    }
    cfg = trial_cfg(params, tiny(tmp_path, workers=1), seed=3)
    w = cfg.env.rewards
    # The paper's top humanoid trial: λ = 2.54 · (0.81, 0.02, 0.17).
    assert (w.throw, w.stability, w.roll) == pytest.approx((2.54 * 0.81, 2.54 * 0.02, 2.54 * 0.17))
    assert cfg.curriculum.stability_threshold == 0.22 and cfg.curriculum.accuracy_threshold == 0.51
    assert cfg.ppo.desired_kl == 0.02 and cfg.ppo.value_loss_coef == 0.98 and cfg.env.seed == 3
    assert cfg.env.observe_foot_pitch and not cfg.env.observe_body_roll
    # A trial of a study made before the feet-pitch switch existed trains without it.
    old = {k: v for k, v in params.items() if k != "observe_foot_pitch"}
    assert not trial_cfg(old, tiny(tmp_path, workers=1), seed=3).env.observe_foot_pitch
    # compare() caches its runs by parameter set: another best trial trains afresh.
    assert params_digest(old) == params_digest({**old, "observe_foot_pitch": False})
    assert params_digest(old) != params_digest(params) != params_digest({**params, "gru": True})
    path = write_best_preset(tiny(tmp_path), params, tmp_path / "best.json")
    loaded = tr.TrainCfg.from_dict(json.loads(path.read_text()))
    assert loaded.env.rewards == w and loaded.max_iterations == 200 and loaded.env.num_envs == presets.CPU_NUM_ENVS


@pytest.mark.slow
def test_tiny_study_two_workers_resume_and_report(tmp_path, capsys, monkeypatch):
    cfg = tiny(tmp_path)
    result = tune(cfg, log=lambda *_: None)
    study = optuna.load_study(study_name="tiny", storage=cfg.storage_url)
    assert len(_finished(study)) >= 3 and result["best_trial"] is not None
    assert (tmp_path / "tiny.db").exists()
    # Trial 0 is the preset's own settings (the baseline).
    assert study.trials[0].user_attrs.get("baseline") is True
    assert study.trials[0].params == pytest.approx(default_params(cfg.preset))
    # Two processes ran trials: their run directories exist.
    assert len(list((tmp_path / "tiny").glob("trial-*"))) == len(study.get_trials())
    # Interrupt: a trial left RUNNING by a worker that died (its heartbeat stopped), and one of a
    # live worker (heartbeat fresh); the study asked for more trials.
    import time

    import throwlab.tune as tune_module

    monkeypatch.setattr(tune_module, "GRACE_S", 5)
    storage = tune_module._storage(cfg)
    study = optuna.load_study(study_name="tiny", storage=storage)
    orphan = study.ask()
    storage.record_heartbeat(orphan._trial_id)
    assert orphan.number == len(study.get_trials()) - 1
    # Past the 5 s grace: SQLite's clock (CURRENT_TIMESTAMP, which Optuna compares heartbeats with)
    # has a resolution of 1 s, so 5.5 s can read as 4.
    time.sleep(7.0)
    live = study.ask()
    storage.record_heartbeat(live._trial_id)
    more = tiny(tmp_path, trials=5, workers=1)
    tune(more, log=print)
    out = capsys.readouterr().out
    assert "1 running in other workers, 1 trial(s) of dead workers marked failed" in out
    study = optuna.load_study(study_name="tiny", storage=cfg.storage_url)
    assert len(_finished(study)) >= 5
    assert study.trials[orphan.number].state == optuna.trial.TrialState.FAIL
    text, best = report(more)
    assert "| parameter | importance (%) | top trial |" in text and "stability_threshold" in text and best
    result = compare(more, best, seeds=(100,), log=lambda *_: None)
    assert set(result) == {"default", "tuned"} and result["tuned"]["seeds"] == [100]
    assert "Tuned vs default" in compare_markdown(result)
    # CLI: the report and a best preset that `throwlab train --config` accepts.
    assert main(["tune", "report", "--study", "tiny", "--out-dir", str(tmp_path), "--preset", more.preset]) == 0
    out = capsys.readouterr().out
    assert "best parameters as a training config" in out
    best_json = tmp_path / "tiny-best.json"
    assert main(["train", "--config", str(best_json), "--max-iterations", "1", "--run-dir", str(tmp_path / "r")]) == 0
    assert (
        json.loads((tmp_path / "r" / "config.json").read_text())["env"]["rewards"]
        == json.loads(best_json.read_text())["env"]["rewards"]
    )


def test_other_workers_start_after_the_baseline_is_claimed(tmp_path):
    """SQLite cannot lock a WAITING trial for one worker (optuna/optuna#4002): the launcher holds
    the other workers back until the first has claimed the enqueued baseline."""
    import threading

    from throwlab.tune import _wait_for_waiting_trials_claimed

    study = optuna.create_study(study_name="w", storage=f"sqlite:///{tmp_path / 'w.db'}")
    study.enqueue_trial({"x": 1.0})

    class Alive:
        def is_alive(self):
            return True

    claim = threading.Timer(0.5, lambda: study.ask({"x": optuna.distributions.FloatDistribution(0, 2)}))
    claim.start()
    _wait_for_waiting_trials_claimed(study, Alive(), timeout_s=60)
    states = [t.state for t in study.get_trials()]  # read before joining: the wait must have seen the claim
    claim.join()
    assert states == [optuna.trial.TrialState.RUNNING]

    class Dead:
        def is_alive(self):
            return False

    study.enqueue_trial({"x": 0.5})  # nobody claims it, but the first worker is gone: no hang
    _wait_for_waiting_trials_claimed(study, Dead(), timeout_s=60)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def postgres_url():
    """A throwaway PostgreSQL server on loopback (as the `postgres` user when run as root)."""
    initdb = shutil.which("initdb") or "/usr/lib/postgresql/15/bin/initdb"
    pg_ctl = shutil.which("pg_ctl") or "/usr/lib/postgresql/15/bin/pg_ctl"
    if not (os.path.exists(initdb) and os.path.exists(pg_ctl)):
        pytest.skip("PostgreSQL server binaries not installed (.ci/run installs them)")
    as_user = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
    data = Path(tempfile.mkdtemp(prefix="throwlab-pg-"))
    if as_user:
        shutil.chown(data, "postgres")
    port = _free_port()

    def run(*cmd):
        # No pipes: the server pg_ctl starts would hold them open; its log goes to a file.
        subprocess.run([*as_user, *cmd], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120)

    run(initdb, "-D", str(data / "db"), "-A", "trust", "-U", "throwlab")
    opts = f"-p {port} -k {data} -c listen_addresses=127.0.0.1"
    run(pg_ctl, "-D", str(data / "db"), "-l", str(data / "server.log"), "-o", opts, "-w", "start")
    try:
        subprocess.run(
            [
                "psql",
                "-h",
                "127.0.0.1",
                "-p",
                str(port),
                "-U",
                "throwlab",
                "-d",
                "postgres",
                "-c",
                "CREATE DATABASE tune",
            ],
            check=True,
            capture_output=True,
            timeout=60,
        )
        yield f"postgresql+psycopg://throwlab@127.0.0.1:{port}/tune"
    finally:
        run(pg_ctl, "-D", str(data / "db"), "-m", "fast", "-w", "stop")
        shutil.rmtree(data, ignore_errors=True)


def test_bad_storage_missing_study_and_mismatched_workers_are_one_line_errors(tmp_path, capsys):
    from throwlab.tune import _study

    for url in ("notaurl", "postgresql+nodriver://u@localhost/db", f"sqlite:///{tmp_path}/file.db/sub/x.db"):
        (tmp_path / "file.db").write_text("")
        assert main(["tune", "report", "--study", "s", "--storage", url]) == 2
        err = capsys.readouterr().err
        assert err.startswith("throwlab: error: cannot open the tuning storage") and err.count("\n") == 1
    assert main(["tune", "report", "--study", "missing", "--out-dir", str(tmp_path)]) == 2
    assert "no study 'missing'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="must be letters, digits"):
        TuneCfg(study="a/b")
    cfg = tiny(tmp_path)
    _study(cfg, create=True)
    with pytest.raises(
        ValueError, match="runs with preset 'quadruped_arm-distance-full' .not 'quadruped_arm-general-full'."
    ):
        _study(dataclasses.replace(cfg, preset="quadruped_arm-general-full"), create=True)
    # A study another tool made (no budget recorded): neither reported nor joined.
    import optuna

    url = f"sqlite:///{tmp_path}/foreign.db"
    optuna.create_study(study_name="foreign", storage=url).optimize(lambda t: t.suggest_float("x", 0, 1), n_trials=2)
    assert main(["tune", "report", "--study", "foreign", "--storage", url]) == 2
    err = capsys.readouterr().err
    assert "was not created by throwlab tune" in err and err.count("\n") == 1
    with pytest.raises(ValueError, match="was not created by throwlab tune"):
        _study(dataclasses.replace(cfg, study="foreign", storage=url), create=True)


def _worker_cmd(tmp_path, storage: str, trials: int) -> list[str]:
    """One `throwlab tune` process with one worker: a machine joining the study."""
    import sys

    return [
        sys.executable, "-m", "throwlab.cli", "tune", "--preset", "quadruped_arm-distance-full",
        "--study", "shared", "--trials", str(trials), "--workers", "1", "--iterations", "2",
        "--num-envs", "16", "--eval-episodes", "4", "--out-dir", str(tmp_path), "--tiny-network",
        "--storage", storage,
    ]  # fmt: skip


def _trials_of(storage: str, pid: int, states=None):
    try:
        study = optuna.load_study(study_name="shared", storage=storage)
    except KeyError:  # not created yet
        return []
    return [
        t
        for t in study.get_trials(deepcopy=False, states=states)
        if str(t.user_attrs.get("worker", "")).endswith(f":{pid}")
    ]


def _wait_until(condition, timeout_s: float, what: str) -> None:
    import time

    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.2)


def _workers_join_and_one_dies(tmp_path, storage: str) -> None:
    """Workers A and B share a study; B is killed (SIGKILL) in the middle of a trial; C joins later.
    Every trial of the live workers finishes, the study reaches its count, and only B's trial is
    left unfinished (running until its heartbeat's grace runs out, then failed by a later worker)."""
    import signal

    trials = 4
    # Three workers on this machine's cores: one thread each, as a 1-CPU machine of a cluster runs.
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "OMP_NUM_THREADS": "1"}
    running = (optuna.trial.TrialState.RUNNING,)
    log = open(tmp_path / "workers.log", "w")
    a = subprocess.Popen(_worker_cmd(tmp_path, storage, trials), stdout=log, stderr=log, env=env)
    # A enqueues and claims the baseline before B starts (SQLite cannot lock a waiting trial).
    _wait_until(lambda: _trials_of(storage, a.pid, running), 120, "worker A's first trial")
    b = subprocess.Popen(_worker_cmd(tmp_path, storage, trials), stdout=log, stderr=log, env=env)
    _wait_until(lambda: _trials_of(storage, b.pid, running), 120, "worker B's first trial")
    b.send_signal(signal.SIGKILL)
    b.wait(timeout=30)
    c = subprocess.Popen(_worker_cmd(tmp_path, storage, trials), stdout=log, stderr=log, env=env)
    assert a.wait(timeout=600) == 0 and c.wait(timeout=600) == 0, (tmp_path / "workers.log").read_text()[-2000:]
    study = optuna.load_study(study_name="shared", storage=storage)
    assert len(_finished(study)) >= trials
    finished = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    for pid in (a.pid, c.pid):
        assert _trials_of(storage, pid), f"worker {pid} ran no trial"
        assert all(t.state in finished for t in _trials_of(storage, pid)), [t.state for t in _trials_of(storage, pid)]
    dead = _trials_of(storage, b.pid)
    assert dead and all(t.state in (*running, optuna.trial.TrialState.FAIL) for t in dead)
    # Every trial is some worker's: none was lost or run twice.
    assert all(t.user_attrs.get("worker") for t in study.get_trials() if t.state != optuna.trial.TrialState.WAITING)


@pytest.mark.slow
def test_workers_join_and_die_on_sqlite(tmp_path):
    _workers_join_and_one_dies(tmp_path, f"sqlite:///{tmp_path / 'shared.db'}")


@pytest.mark.slow
def test_workers_join_and_die_on_postgresql(tmp_path, postgres_url):
    _workers_join_and_one_dies(tmp_path, postgres_url)
    assert not list(tmp_path.glob("*.db"))  # nothing went to SQLite
    text, best = report(study_cfg(TuneCfg(study="shared", storage=postgres_url, out_dir=str(tmp_path))))
    assert best and "postgresql" in text
