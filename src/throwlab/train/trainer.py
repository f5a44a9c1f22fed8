"""The trainer: rsl_rl's runner on the env, the curriculum, progress, checkpoints and evaluations at each iteration boundary."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, TextIO

import torch
from rsl_rl.env import VecEnv

from throwlab import curriculum as cur
from throwlab.cpus import usable_cpus
from throwlab.obs_terms import PRIVILEGED_TERMS
from throwlab.tasks.throw import ThrowEnv
from throwlab.train.cfg import CHECKPOINT_GLOB, TrainCfg, distributed_rank_cfg
from throwlab.train.distill import load_teacher
from throwlab.train.lock import RunLock
from throwlab.train.records import (
    EvalRecord,
    IterationRecord,
    RecordFiles,
    eta_s,
    eval_error_text,
    iteration_line,
    read_records,
    truncate_csv,
)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped the run at an iteration boundary; its checkpoint is exactly
    "after iteration k" and ``--resume`` continues as if it had not stopped."""

    def __init__(self, signal_name: str, exit_code: int, message: str) -> None:
        super().__init__(message)
        self.signal_name, self.exit_code = signal_name, exit_code


class StopTraining(Exception):  # noqa: N818 (a signal, not an error)
    """Raised at an iteration boundary to end a run early (target met)."""


FINE_TUNE_START_LEARNING_RATE = 1e-5
"""The learning rate of a fine-tune's first actor update (rsl_rl's adaptive schedule's floor)."""


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class _IterationEnv(VecEnv):
    """Delegates to a ThrowEnv and calls back at iteration boundaries (rsl_rl sees a plain VecEnv)."""

    def __init__(
        self, env: ThrowEnv, steps_per_iteration: int, on_start, on_rollout_end, *, teacher_group: bool = False
    ) -> None:
        """``teacher_group``: the observations also hold ``teacher``, the policy group followed by the
        privileged terms (:meth:`ThrowEnv.privileged_observations`), what a distillation's teacher observes."""
        self.env = env
        self.num_envs, self.num_actions = env.num_envs, env.num_actions
        self.max_episode_length, self.device, self.cfg = env.max_episode_length, env.device, env.cfg
        self._steps, self._k = steps_per_iteration, 0
        self._on_start, self._on_rollout_end = on_start, on_rollout_end
        self._teacher_group = teacher_group

    def _with_teacher(self, obs):
        if not self._teacher_group:
            return obs
        out = obs.copy()  # the env's own TensorDict stays as it is
        out["teacher"] = torch.cat([obs["policy"], self.env.privileged_observations()], dim=1)
        return out

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self.env.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.env.episode_length_buf = value

    def get_observations(self):
        return self._with_teacher(self.env.get_observations())

    def step(self, actions: torch.Tensor):
        if self._k == 0:
            self._on_start()
        obs, rewards, dones, extras = self.env.step(actions)
        self._k += 1
        if self._k == self._steps:
            self._k = 0
            self._on_rollout_end()
        return self._with_teacher(obs), rewards, dones, extras


class Trainer:
    """Builds env + runner for a :class:`TrainCfg` and runs it in a run directory."""

    def __init__(
        self,
        cfg: TrainCfg,
        run_dir: str | Path,
        *,
        out: TextIO | None = None,
        quiet: bool = False,
        on_iteration=None,
    ) -> None:
        """``on_iteration(record)`` is called after each iteration's book-keeping; a true return value
        stops the run there (saved, metrics ``stopped_early``), e.g. a pruned tuning trial."""
        from rsl_rl.runners import DistillationRunner, OnPolicyRunner

        cfg, self.rank, self.world_size = distributed_rank_cfg(cfg, os.environ)
        if self.rank > 0:  # torchrun: rank 0 owns the run directory and the terminal
            run_dir, quiet = Path(run_dir) / f"rank{self.rank}", True
        self.cfg = cfg
        self.on_iteration = on_iteration
        self.run_dir = Path(run_dir)
        # One writer per run directory, from before its first file is written until close().
        self.lock = RunLock(self.run_dir).acquire()
        try:
            self._build(cfg, out=out, quiet=quiet, Runner=DistillationRunner if cfg.distill_from else OnPolicyRunner)
        except BaseException:
            self.lock.release()
            raise

    def _build(self, cfg: TrainCfg, *, out, quiet: bool, Runner) -> None:  # noqa: N803 (a class)
        self.ckpt_dir = self.run_dir / "checkpoints"
        self.ckpt_dir.mkdir(parents=True, exist_ok=True)
        self.out = out or sys.stdout
        self.quiet = quiet
        self._rsl_log = open(self.run_dir / "rsl_rl.log", "a")  # noqa: SIM115 (closed in close())
        _atomic_write_text(self.run_dir / "config.json", json.dumps(cfg.to_dict(), indent=2))

        # rsl_rl draws network initialisation and action noise from torch's global generator.
        torch.manual_seed(cfg.env.seed)
        self.env = ThrowEnv(cfg.env)
        self.cur_state = cur.final_state(cfg.curriculum) if cfg.continues_policy else cur.initial_state(cfg.curriculum)
        self._apply_curriculum()
        teacher = load_teacher(cfg.distill_from, self.env) if cfg.distill_from else None
        self.wrapped = _IterationEnv(
            self.env,
            cfg.ppo.num_steps_per_env,
            self._iteration_start,
            self._rollout_end,
            teacher_group=teacher is not None,
        )
        # rsl_rl's save_interval is never reached by it: throwlab saves (atomically, with infos).
        train_cfg = cfg.ppo.to_rsl_rl(save_interval=10**9)
        if teacher is not None:
            train_cfg = cfg.distill.to_rsl_rl(
                cfg.ppo, student=train_cfg["actor"], teacher=teacher.actor_cfg, save_interval=10**9
            )
        with contextlib.redirect_stdout(self._rsl_log):
            self.runner = Runner(
                self.wrapped, train_cfg, log_dir=str(self.run_dir / "tensorboard"), device=str(self.env.device)
            )
        if cfg.init_policy or teacher is not None:
            from throwlab.policies import load_policy, transfer_actor

            source = teacher if teacher is not None else load_policy(cfg.init_policy)
            transfer_actor(source, self.runner.alg.get_policy(), self.env, drop=PRIVILEGED_TERMS if teacher else ())
        if teacher is not None:
            self.runner.alg.load({"actor_state_dict": teacher.actor.state_dict()}, {"teacher": True}, strict=True)
        self.iteration = 0  # the next iteration to run
        self._freeze_actor_in_warmup()
        self._apply_variation_spread()
        self.env_steps = 0
        self.elapsed_before_s = 0.0
        self.history: list[IterationRecord] = []
        self.first_target_met: IterationRecord | EvalRecord | None = None
        self.evals: list[EvalRecord] = []
        self._eval_s = 0.0
        self._t_iter_start: float | None = None
        self._t_rollout_end: float | None = None
        self._t_run_start = time.perf_counter()
        self._csv_path = self.run_dir / "progress.csv"
        self._records = RecordFiles()
        self._stop_signal: int | None = None

    def _freeze_actor_in_warmup(self) -> None:
        """The actor's weights take no gradient during a fine-tune's critic warm-up, and do after;
        the fine-tune's first actor update starts at the adaptive schedule's lowest learning rate."""
        frozen = self.iteration < self.cfg.critic_warmup_iterations
        for param in self.runner.alg.get_policy().parameters():
            param.requires_grad_(not frozen)
        alg = self.runner.alg
        if self.cfg.init_policy and self.iteration == self.cfg.critic_warmup_iterations and alg.schedule == "adaptive":
            # Adam's first steps move every weight by about the learning rate, whatever its
            # gradient: at the run's 1e-3 a trained actor's first update overshot the desired KL
            # at once (its nominal error doubled). From the floor the schedule raises the rate by
            # 1.5 a mini-batch while the KL stays under half the desired one.
            alg.learning_rate = FINE_TUNE_START_LEARNING_RATE
            for group in alg.optimizer.param_groups:
                group["lr"] = FINE_TUNE_START_LEARNING_RATE

    def variation_spread(self, iteration: int) -> float:
        """The robot variation's spread for ``iteration`` (TrainCfg.variation_ramp_iterations)."""
        ramp = self.cfg.variation_ramp_iterations
        if ramp == 0:
            return 1.0
        return min(1.0, max(0.0, (iteration - self.cfg.critic_warmup_iterations) / ramp))

    def _apply_variation_spread(self) -> None:
        self.env.set_variation_spread(self.variation_spread(self.iteration))

    # --- curriculum and threads ---

    def _apply_curriculum(self) -> None:
        if self.cfg.curriculum.kind == "none":
            return
        self.env.set_difficulty(
            cur.difficulty(self.cur_state, self.cfg.curriculum, full_body=self.cfg.env.body_mode == "full")
        )

    def _cap_action_std(self) -> None:
        """The optional std schedule (PPOCfg.final_noise_std), for the iteration about to start."""
        ppo = self.cfg.ppo
        if ppo.final_noise_std is None:
            return
        frac = min(1.0, self.iteration / max(1, self.cfg.max_iterations - 1))
        cap = ppo.init_noise_std + frac * (ppo.final_noise_std - ppo.init_noise_std)
        dist = self.runner.alg.get_policy().distribution
        with torch.no_grad():
            if getattr(dist, "std_type", "scalar") == "log":
                dist.log_std_param.clamp_(max=math.log(cap))
            else:
                dist.std_param.clamp_(max=cap)

    def _threads(self, n: int) -> None:
        torch.set_num_threads(n if n > 0 else usable_cpus())

    # --- iteration boundaries (called from inside runner.learn) ---

    def _iteration_start(self) -> None:
        now = time.perf_counter()
        if self._t_iter_start is not None:
            self._finish_iteration(now)
        self._t_iter_start = now
        self._threads(self.cfg.rollout_torch_threads)

    def _rollout_end(self) -> None:
        self._t_rollout_end = time.perf_counter()
        self._threads(self.cfg.update_torch_threads)

    def _finish_iteration(self, now: float) -> None:
        """Book-keeping after iteration ``self.iteration`` (rollout + PPO update) is complete."""
        cfg, env = self.cfg, self.env
        stats = env.pop_stats()
        collect_s = self._t_rollout_end - self._t_iter_start
        total_s = now - self._t_iter_start
        steps = cfg.env.num_envs * cfg.ppo.num_steps_per_env
        self.env_steps += steps
        d = env.difficulty
        at_final = self._at_final_difficulty()
        rec = IterationRecord(
            iteration=self.iteration,
            elapsed_s=self.elapsed_before_s + now - self._t_run_start - self._eval_s,
            env_steps=self.env_steps,
            steps_per_s=steps / total_s,
            ppo_share=(total_s - collect_s) / total_s,
            throw_error_m=stats.mean_throw_error_m,
            accuracy=stats.accuracy,
            stability=stats.stability,
            episodes=stats.episodes,
            falls=stats.falls,
            divergences=stats.divergences,
            target_r_max_m=d.target_r_range_m[1],
            body_action_scale=d.body_action_scale,
            stability_wait_s=d.stability_wait_s,
            privileged_noise_blend=d.privileged_noise_blend,
        )
        self.history.append(rec)
        self._records.append(rec, self._csv_path)
        evaluation = None
        if cfg.eval_every and (self.iteration + 1) % cfg.eval_every == 0:
            evaluation = self._evaluate(rec, at_final)
        writer = self.runner.logger.writer
        if writer is not None:
            writer.add_scalar("Perf/ppo_update_share", rec.ppo_share, rec.iteration)
            writer.add_scalar("Curriculum/accuracy", rec.accuracy, rec.iteration)
            writer.add_scalar("Curriculum/stability", rec.stability, rec.iteration)
            writer.add_scalar("Curriculum/variation_spread", env.variation_spread, rec.iteration)
        # Curriculum for the next iteration (a fine-tuned run stays at its end).
        self.cur_state = (
            self.cur_state
            if cfg.continues_policy
            else cur.update(
                self.cur_state,
                cfg.curriculum,
                accuracy=stats.accuracy,
                stability=stats.stability,
                iteration=self.iteration,
                max_iterations=cfg.max_iterations,
            )
        )
        self._apply_curriculum()
        self.iteration += 1
        self._freeze_actor_in_warmup()
        self._apply_variation_spread()
        self._cap_action_std()
        self._progress(rec)
        last = self.iteration >= cfg.max_iterations
        if last or self.iteration == 1 or self.iteration % cfg.save_every == 0:
            self.save()  # after the first iteration too: a stopped run always has one to resume
        if self.on_iteration is not None and self.on_iteration(rec):
            self.save()
            raise StopTraining
        if self._stop_signal is not None and not last:
            # The iteration is whole (rollout and update): save exactly "after iteration k".
            name = signal.Signals(self._stop_signal).name
            path = self.save()
            raise Interrupted(
                name,
                128 + self._stop_signal,
                f"{name}: stopped after iteration {self.iteration}; saved {path}. Continue with --resume {self.run_dir}",
            )
        met = self._eval_met(evaluation) if cfg.eval_every else self._target_met(rec, at_final)
        if self.first_target_met is None and met:
            self.first_target_met = evaluation if cfg.eval_every else rec
            if cfg.stop.throw_error_m is not None and cfg.stop.stop_at_target:
                self.save()
                raise StopTraining
        if cfg.stop.max_minutes is not None and rec.elapsed_s >= 60.0 * cfg.stop.max_minutes and not last:
            if not self.quiet:
                print(f"  training budget of {cfg.stop.max_minutes:g} min reached: stopping", file=self.out, flush=True)
            self.save()
            raise StopTraining

    def _threshold(self) -> float:
        stop = self.cfg.stop
        return stop.throw_error_m if stop.throw_error_m is not None else 0.3

    def _target_met(self, rec: IterationRecord, at_final: bool) -> bool:
        ok = math.isfinite(rec.throw_error_m) and rec.throw_error_m <= self._threshold()
        return (
            ok and rec.stability >= self.cfg.stop.stability and (at_final or not self.cfg.stop.require_final_difficulty)
        )

    def _eval_met(self, ev: EvalRecord | None) -> bool:
        if ev is None:
            return False
        stop = self.cfg.stop
        e = ev.target_error_m if stop.every_target else ev.throw_error_m
        ok = math.isfinite(e) and e <= self._threshold()
        if stop.every_target:
            ok = ok and ev.thrown_rate >= stop.min_thrown
        final = ev.final_difficulty or not self.cfg.stop.require_final_difficulty
        stability = ev.sampled_stability if self.cfg.eval_sampled else ev.stability
        return ok and stability >= self.cfg.stop.stability and final

    def _at_final_difficulty(self) -> bool:
        """The env's difficulty during the iteration just run is the curriculum's last."""
        cc, d = self.cfg.curriculum, self.env.difficulty
        if cc.kind == "quadruped_distance":
            body_ok = d.body_action_scale >= 1.0 - 1e-9 or not cc.ramp_body_scale
            return body_ok and d.stability_wait_s >= cc.final_wait_s - 1e-9
        if cc.kind in ("general", "humanoid_distance"):
            return d.target_r_range_m[1] >= cc.final_range_m[1] - 1e-9
        return True

    def _evaluate(self, rec: IterationRecord, at_final: bool) -> EvalRecord:
        """Deterministic policy (and sampled, with ``eval_sampled``), held-out targets, domain
        randomisation on, at the current difficulty (its range replaced by ``eval_r_range_m``, its
        privileged-observation blend by 1 with ``eval_deployed``)."""
        from throwlab.evaluate import evaluate_policy
        from throwlab.policies import Policy, build_actor, runner_actor_cfg

        t0 = time.perf_counter()
        self._threads(self.cfg.rollout_torch_threads)
        knobs = self.env.difficulty
        if self.cfg.eval_r_range_m is not None:
            knobs = dataclasses.replace(knobs, target_r_range_m=tuple(self.cfg.eval_r_range_m))
        if self.cfg.eval_deployed:
            knobs = dataclasses.replace(knobs, privileged_noise_blend=1.0)
        # Building the copy draws initial weights from torch's global generator: put it back after,
        # so that evaluating does not change the training run's random stream.
        rng = torch.get_rng_state()
        # A fresh copy: a recurrent actor's memory belongs to the training rollout.
        layouts = self.env.observation_layouts()
        weights = {k: v.detach().clone() for k, v in self.runner.alg.get_policy().state_dict().items()}
        actor = build_actor(*runner_actor_cfg(self.runner), layouts, self.env.num_actions, weights)
        policy = Policy(actor, self.cfg.env, knobs, layouts, {})
        result = evaluate_policy(policy, num_episodes=self.cfg.eval_episodes, seed=self.cfg.eval_seed)
        sampled = (
            evaluate_policy(policy, num_episodes=self.cfg.eval_episodes, seed=self.cfg.eval_seed, sample_actions=True)
            if self.cfg.eval_sampled
            else None
        )
        torch.set_rng_state(rng)
        ev = EvalRecord(
            iteration=rec.iteration,
            elapsed_s=rec.elapsed_s,
            env_steps=rec.env_steps,
            throw_error_m=result.mean_throw_error_m,
            throw_error_std_m=result.std_throw_error_m,
            stability=result.stability_rate,
            final_difficulty=at_final,
            sampled_throw_error_m=sampled.mean_throw_error_m if sampled else math.nan,
            sampled_stability=sampled.stability_rate if sampled else math.nan,
            target_error_m=result.mean_target_error_m,
            thrown_rate=result.thrown_rate,
        )
        self.evals.append(ev)
        self._records.append(ev, self.run_dir / "eval.csv")
        if not self.quiet:
            print(
                f"  eval @ it {ev.iteration + 1}: {eval_error_text(result)}, "
                f"stable {ev.stability:.2f} ({self.cfg.eval_episodes} held-out targets, deterministic)"
                + (
                    f"; sampled actions: {eval_error_text(sampled, std=False)}, stable {ev.sampled_stability:.2f}"
                    if sampled
                    else ""
                ),
                file=self.out,
                flush=True,
            )
        self._eval_s += time.perf_counter() - t0
        return ev

    def _progress(self, rec: IterationRecord) -> None:
        if self.quiet:
            return
        done, total = self.iteration, self.cfg.max_iterations
        eta = eta_s(rec.elapsed_s - self.elapsed_before_s, len(self.history), total - done)
        spread = self.variation_spread(rec.iteration) if self.cfg.variation_ramp_iterations else None
        line = iteration_line(rec, done, total, eta, spread)
        print(line, file=self.out, flush=True)

    # --- checkpoints ---

    def save(self) -> Path:
        """Atomic checkpoint after iteration ``self.iteration − 1``."""
        it = self.iteration - 1
        path = self.ckpt_dir / f"model_{it:05d}.pt"
        tmp = path.with_name(path.name + ".tmp")
        infos = {
            "throwlab_iteration": self.iteration,
            "curriculum": self.cur_state.to_dict(),
            "env_steps": self.env_steps,
            "elapsed_s": self.history[-1].elapsed_s if self.history else self.elapsed_before_s,
            "env_rng": self.env.rng_state()[0],
            "noise_rng": self.env.rng_state()[1],
            "torch_rng": torch.get_rng_state(),
            "observation_layouts": self.env.observation_layouts(),
            "first_target_met": dataclasses.asdict(self.first_target_met) if self.first_target_met else None,
        }
        self.runner.current_learning_iteration = it
        self.runner.save(str(tmp), infos=infos)
        os.replace(tmp, path)
        return path

    def load(self, path: str | Path) -> None:
        """Continue from a checkpoint: weights, optimiser, normaliser, iteration, curriculum, RNGs."""
        from throwlab.policies import safe_torch_load

        # Read once with torch's safe loader (rsl_rl's own load unpickles anything), then handed
        # to rsl_rl's algorithm as its runner's load would.
        data = safe_torch_load(path, "checkpoint")
        infos = data.get("infos") if isinstance(data, dict) else None
        if not isinstance(infos, dict) or "throwlab_iteration" not in infos:
            raise ValueError(f"{path} is not a throwlab checkpoint (no training state in it)")
        try:
            if self.runner.alg.load(data, None, True):
                self.runner.current_learning_iteration = data["iter"]
        except Exception as err:  # weights of another network, a damaged state
            raise ValueError(f"cannot load checkpoint {path}: {str(err)[:200]}") from None
        self.iteration = int(infos["throwlab_iteration"])
        self.runner.current_learning_iteration = self.iteration
        self._freeze_actor_in_warmup()
        self._apply_variation_spread()
        self.cur_state = cur.CurriculumState.from_dict(infos["curriculum"])
        self._apply_curriculum()
        self.env_steps = int(infos["env_steps"])
        self.elapsed_before_s = float(infos["elapsed_s"])
        self.env.set_rng_state((infos["env_rng"], infos["noise_rng"]))
        torch.set_rng_state(infos["torch_rng"])
        if infos.get("first_target_met"):
            first = infos["first_target_met"]
            self.first_target_met = EvalRecord(**first) if "final_difficulty" in first else IterationRecord(**first)
        # Rows written after this checkpoint (a run killed between checkpoints) are redone: drop them.
        for path in (self._csv_path, self.run_dir / "eval.csv"):
            truncate_csv(path, self.iteration)
        self._records.forget()
        # The iterations done so far, for the metrics (a finished run resumed to write them again).
        self.history = read_records(self._csv_path, IterationRecord)

    # --- the loop ---

    def _on_signal(self, signum: int, frame) -> None:
        """First SIGINT/SIGTERM: finish the iteration under way, save, stop. A second: stop at once,
        keeping the last checkpoint (the half-done iteration is lost, never saved half-applied)."""
        if self._stop_signal is not None:
            raise KeyboardInterrupt
        self._stop_signal = signum
        print(
            f"\n{signal.Signals(signum).name}: stopping after the current iteration (send it again to stop at once)",
            file=self.out,
            flush=True,
        )

    @contextlib.contextmanager
    def _signals_stop_at_boundary(self):
        """SIGINT and SIGTERM (what `timeout`, schedulers and container stops send) stop the run at
        the next iteration boundary; only the main thread can install handlers (else: unchanged)."""
        previous = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, self._on_signal)
        except ValueError:  # not the main thread
            pass
        try:
            yield
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def run(self) -> dict[str, Any]:
        remaining = self.cfg.max_iterations - self.iteration
        stopped_early = False
        self._t_run_start = time.perf_counter()
        if remaining > 0:
            if self.iteration > 0 or self.cfg.continues_policy:
                # At the final difficulty from the start: episodes reset together would end together.
                self.env.stagger_episodes(torch.Generator().manual_seed(self.cfg.env.seed + self.iteration))
            try:
                with self._signals_stop_at_boundary(), contextlib.redirect_stdout(self._rsl_log):
                    self.runner.learn(num_learning_iterations=remaining)
                    # The last iteration's update has finished inside learn(): book it.
                    self._finish_iteration(time.perf_counter())
            except StopTraining:
                stopped_early = True
            except Interrupted as stop:
                print(f"\n{stop}", file=self.out, flush=True)
                raise
            except KeyboardInterrupt:
                last = latest_checkpoint(self.run_dir) if list(self.ckpt_dir.glob(CHECKPOINT_GLOB)) else None
                print(
                    f"\nstopped at once; the iteration under way is lost. Last checkpoint: {last}"
                    + (f". Continue with --resume {self.run_dir}" if last else ""),
                    file=self.out,
                )
                raise
        # The policy first, then the finished marker (each written atomically): a run whose policy
        # could not be written is not marked finished, and --resume writes both.
        self.save_policy()
        self._drop_rsl_rl_model_copies()
        return self._write_metrics(stopped_early)

    def _drop_rsl_rl_model_copies(self) -> None:
        """rsl_rl's runner writes its own model_*.pt into its log directory (``tensorboard/``) at
        the first and last iteration; ``checkpoints/`` and ``policy.pt`` hold the run, so those
        copies are removed (a run directory holds each model once)."""
        for copy in (self.run_dir / "tensorboard").glob("model_*.pt"):
            with contextlib.suppress(OSError):
                copy.unlink()

    def save_policy(self) -> Path:
        """The actor as a policy file (``policy.pt``) with the difficulty it ended at."""
        from throwlab.policies import save_policy

        difficulty = self.env.difficulty
        last = self.history[-1] if self.history else None
        meta = {
            "preset": self.cfg.preset,
            "iterations": self.iteration,
            "env_steps": self.env_steps,
            "train_minutes": (last.elapsed_s / 60) if last else 0.0,
        }
        return save_policy(self.run_dir / "policy.pt", self.runner, self.env, difficulty, meta)

    def _write_metrics(self, stopped_early: bool) -> dict[str, Any]:
        last = self.history[-1] if self.history else None
        tail = self.history[-5:]
        metrics = {
            "preset": self.cfg.preset,
            "iterations": self.iteration,
            "env_steps": self.env_steps,
            "minutes": (last.elapsed_s / 60) if last else 0.0,
            "stopped_early": stopped_early,
            "final": dataclasses.asdict(last) if last else None,
            "last5_mean_throw_error_m": _nanmean([r.throw_error_m for r in tail]),
            "last5_mean_stability": _nanmean([r.stability for r in tail]),
            "mean_ppo_share": _nanmean([r.ppo_share for r in self.history]),
            "first_target_met": dataclasses.asdict(self.first_target_met) if self.first_target_met else None,
            "curriculum": self.cur_state.to_dict(),
        }
        _atomic_write_text(self.run_dir / "metrics.json", json.dumps(metrics, indent=2))
        return metrics

    def close(self) -> None:
        writer = self.runner.logger.writer
        if writer is not None:
            with contextlib.suppress(Exception):
                self.runner.logger.stop_logging_writer()
        self._rsl_log.close()
        self.lock.release()


def _nanmean(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan


def latest_checkpoint(run_dir: str | Path) -> Path:
    files = sorted((Path(run_dir) / "checkpoints").glob(CHECKPOINT_GLOB))
    if not files:
        raise FileNotFoundError(
            f"no checkpoints in {Path(run_dir) / 'checkpoints'}: the run stopped before its first iteration "
            "finished, so there is nothing to resume; start it again with the same command"
        )
    return files[-1]
