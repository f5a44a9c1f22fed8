"""What the benchmarks compare: both sides of a ratio do the same physics."""

import mujoco
import mujoco.batch
import numpy as np
import torch

from throwlab.bench import replay_batch
from throwlab.sim.mujoco_cpu import STEP_STAGE
from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg


def test_bench_env_raw_side_steps_the_envs_very_physics_bit_for_bit():
    """Raw mujoco.batch stepped from each state the env's simulator stepped from (random actions:
    releases, falls and resets happen; per-env base masses are randomised) ends in the state the
    env's simulator reached, exactly. A raw batch without the env's masses does not."""
    env = ThrowEnv(ThrowEnvCfg(robot="quadruped_arm", num_envs=6, num_threads=1, seed=0))
    before, after, sensors = [], [], []
    sim_step = env.sim.step

    def recorded(decimation: int) -> torch.Tensor:
        before.append(env.sim.batch.state.copy())
        out = sim_step(decimation)
        after.append(env.sim.batch.state.copy())
        sensors.append(env.sim.batch.bind("sensordata").copy())
        return out

    env.sim.step = recorded
    generator = torch.Generator().manual_seed(0)
    for _ in range(60):
        env.step(0.5 * torch.randn(6, env.num_actions, generator=generator))
    assert env.pop_stats().episodes > 0  # resets were replayed too

    def replay_error(raw, stage=mujoco.mjtStage.mjSTAGE_NONE) -> tuple[float, float]:
        """Largest difference in the state and in the sensors after the step, over all steps."""
        worst_state = worst_sensors = 0.0
        for start, end, read in zip(before, after, sensors, strict=True):
            raw.state[:] = start
            raw.step(nstep=env.decimation, stage=stage)
            worst_state = max(worst_state, float(np.abs(raw.state - end).max()))
            worst_sensors = max(worst_sensors, float(np.abs(raw.bind("sensordata") - read).max()))
        return worst_state, worst_sensors

    assert replay_error(replay_batch(env.sim.batch, 1))[0] == 0.0
    # The second raw side does the simulator's MuJoCo work: the same state and the same (current)
    # sensor readings after every step; without the stage, the readings are a substep old.
    assert replay_error(replay_batch(env.sim.batch, 1, current_sensors=True), STEP_STAGE) == (0.0, 0.0)
    assert replay_error(replay_batch(env.sim.batch, 1, current_sensors=True))[1] > 1e-3
    assert replay_error(mujoco.batch.Batch(env.sim.batch.model, 6, nthread=1))[0] > 1e-6
