"""Why the PD gains cost the --robust policies: when they release, and whether their throwing
joints' targets are saturated.

    python results/studies/robustness/humanoid-general-robust-joint-history/diagnosis/release_timing.py POLICY R_LOW R_HIGH

1. E at kp x 0.8 / 1.0 / 1.2 with the minimum release time at the policy's own 0.30 s and moved to
   0.34 and 0.38 s (100 held-out targets, seed 10000, mean actions, randomisation on): the policy
   commands its release the first step it may, so moving that step is moving its release.
2. E at kp x 1.0 / 0.8 with the release threshold raised from the policy's 1 to 2 and 3 (whether
   the release action rises with the swing, so that a higher threshold would time the release).
3. The release action's mean over 32 targets at each control step 0-21, at kp x 1.0 and 0.8.
4. The share of control steps 0-21 (the wind-up, to the ball's leaving) in which each driven
   joint's target is clipped to its range (64 targets, nominal robot), and the largest |action|.
"""

import dataclasses
import sys

import torch

from throwlab.evaluate import evaluate_policy
from throwlab.policies import load_policy
from throwlab.robustness import parse_perturbations
from throwlab.tasks.throw import ThrowEnv

torch.set_num_threads(1)
path, r_range = sys.argv[1], (float(sys.argv[2]), float(sys.argv[3]))
for kp in (1.0, 0.8, 1.2):
    variation = parse_perturbations([f"kp_scale={kp}"]).variation
    for min_release_s in (0.30, 0.34, 0.38):
        policy = load_policy(path)
        policy.env_cfg = dataclasses.replace(policy.env_cfg, min_release_time_s=min_release_s)
        r = evaluate_policy(policy, num_episodes=100, seed=10000, target_r_range_m=r_range, robot_variation=variation)
        print(
            f"kp x {kp}: release from {min_release_s:.2f} s -> E {r.mean_throw_error_m:.3f} m, "
            f"{100 * r.stability_rate:.0f} % stable, release commanded at {r.median_release_command_s:.2f} s (median), "
            f"{r.mean_release_speed_mps:.2f} m/s, miss along the throw {r.mean_miss_long_m:+.3f} m",
            flush=True,
        )

for kp in (1.0, 0.8):
    variation = parse_perturbations([f"kp_scale={kp}"]).variation
    for threshold in (2.0, 3.0):
        policy = load_policy(path)
        policy.env_cfg = dataclasses.replace(policy.env_cfg, release_threshold=threshold)
        r = evaluate_policy(policy, num_episodes=100, seed=10000, target_r_range_m=r_range, robot_variation=variation)
        print(
            f"kp x {kp}: release threshold {threshold:g} -> E {r.mean_throw_error_m:.3f} m over {r.throws} throws, "
            f"{100 * r.stability_rate:.0f} % stable, release commanded at {r.mean_release_command_s:.3f} s (mean)",
            flush=True,
        )

for kp in (1.0, 0.8):
    policy = load_policy(path)
    variation = parse_perturbations([f"kp_scale={kp}"]).variation
    env = ThrowEnv(dataclasses.replace(policy.env_cfg, num_envs=32, seed=10000, robot_variation=variation))
    env.set_difficulty(policy.difficulty)
    obs = env.reset()
    policy.reset()
    release = []
    for _ in range(22):
        action = policy(obs)
        release.append(float(action[:, -1].mean()))
        obs, _, _, _ = env.step(action)
    print(
        f"kp x {kp}: release action by step 0-21 (threshold {policy.env_cfg.release_threshold:g}):",
        " ".join(f"{v:.1f}" for v in release),
    )

policy = load_policy(path)
env = ThrowEnv(dataclasses.replace(policy.env_cfg, num_envs=64, seed=10000))
env.set_difficulty(policy.difficulty)
obs = env.reset()
policy.reset()
cols, (lo, hi) = env._driven_cols, env.joint_limits.T
clipped = torch.zeros(env.num_actions - 1, dtype=torch.float64)
largest = torch.zeros(env.num_actions - 1)
steps = 22
for _ in range(steps):
    action = policy(obs)
    raw = env.home_joint_pos[cols] + action[:, :-1].double() * env.action_scales_rad()
    clipped += ((raw < lo[cols]) | (raw > hi[cols])).double().mean(0) / steps
    largest = torch.maximum(largest, action[:, :-1].abs().max(0).values.float())
    obs, _, _, _ = env.step(action)
for k in range(env.num_actions - 1):
    name = env.action_joint_names[k]
    print(
        f"{name:24s} target clipped in {100 * float(clipped[k]):5.1f} % of steps 0-21, largest |action| {float(largest[k]):.2f}"
    )
