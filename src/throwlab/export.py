"""``throwlab export``: a policy as ONNX + TorchScript + ``metadata.json`` (its full contract).

The networks are rsl_rl's own export wrappers (``as_onnx`` / ``as_jit``: observation normaliser,
MLP or GRU, deterministic mean), batch 1, float32. The export also records, from a rollout of the
policy in the training env (domain randomisation on, the policy's final difficulty):

- samples of the privileged displacement's distribution
  (:func:`throwlab.evaluate.displacement_distribution`, the same that ``throwlab eval`` uses),
  which the runtime feeds in its place (the policy was trained with it replaced by such noise);
- ``reference.npz``: observation sequences of 4 episodes (until the first ends) and the torch policy's actions on them,
  so any runtime (ours, or a user's C++ one) can check itself against the original.

The export checks ONNX Runtime and TorchScript against the torch policy on those observations
and refuses to finish if an action differs by more than ``tolerance``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import warnings
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from throwlab.deploy.contract import FORMAT, ObservationTerm, PolicyContract
from throwlab.evaluate import displacement_distribution
from throwlab.obs_terms import PRIVILEGED_TERMS
from throwlab.policies import Policy, load_policy
from throwlab.tasks.throw import ThrowEnv
from throwlab.tasks.throw.variation import longest_latency_s

ONNX_FILE = "policy.onnx"
TORCHSCRIPT_FILE = "policy.jit.pt"
REFERENCE_FILE = "reference.npz"
_COMMAND_CONVENTION = (
    "target (θ̃, φ, r): θ̃ = cos(polar angle) ∈ [0, 1] (0: on the ground, height r·θ̃), φ azimuth (rad) from "
    "the robot's heading at the episode start towards its left, r distance (m) from the ground point below the "
    "base at the start; observed as (θ̃, cos φ, sin φ, r)"
)


@dataclass(frozen=True)
class ExportResult:
    directory: Path
    contract: PolicyContract
    max_abs_diff_onnx: float
    """Largest |ONNX − torch| over the reference actions."""
    max_abs_diff_torchscript: float
    reference_steps: int


def policy_fingerprint(policy: Policy) -> str:
    """sha256 over the actor's weights (names, shapes and float32 bytes, in name order)."""
    import hashlib

    h = hashlib.sha256()
    for name, tensor in sorted(policy.actor.state_dict().items()):
        t = tensor.detach().cpu().contiguous()
        h.update(name.encode())
        h.update(str(tuple(t.shape)).encode())
        h.update(t.to(torch.float32).numpy().tobytes() if t.is_floating_point() else t.numpy().tobytes())
    return h.hexdigest()


def _throwlab_version() -> str:
    try:
        return version("throwlab")
    except PackageNotFoundError:
        return "unknown"


def _observation_sequences(policy: Policy, *, num_envs: int, seed: int) -> np.ndarray:
    """(num_envs, T, D) policy observations of one episode per env, until the first episode ends."""
    cfg = dataclasses.replace(policy.env_cfg, num_envs=num_envs, seed=seed)
    env = ThrowEnv(cfg)
    env.set_difficulty(policy.difficulty)
    env.set_displacement_pool(displacement_distribution(policy))
    obs = env.reset()
    policy.reset()
    sequences = []
    with torch.inference_mode():
        for _ in range(env.max_episode_length):
            sequences.append(obs["policy"].clone())
            obs, _, dones, _ = env.step(policy(obs))
            policy.reset(dones)
            if bool(dones.any()):
                break
    return torch.stack(sequences, dim=1).numpy()


def _contract(policy: Policy, env: ThrowEnv, samples: np.ndarray, actor_cfg: dict | None) -> PolicyContract:
    spec, cfg = env.robot, policy.env_cfg
    scale = env.action_scales_rad(policy.difficulty.body_action_scale)
    layout = policy.observation_layouts["policy"]
    recurrent = None
    if actor_cfg and str(actor_cfg.get("class_name", "")).endswith("RNNModel"):
        recurrent = {
            "type": actor_cfg.get("rnn_type", "gru"),
            "num_layers": int(actor_cfg.get("rnn_num_layers", 1)),
            "hidden_size": int(actor_cfg.get("rnn_hidden_dim", 256)),
        }
    joints = spec.actuated_joints
    return PolicyContract(
        format=FORMAT,
        throwlab_version=_throwlab_version(),
        robot=cfg.robot,
        task=cfg.task,
        body_mode=cfg.body_mode,
        preset=str(policy.meta.get("preset", "")),
        joint_names=tuple(joints),
        home_joint_pos_rad=tuple(float(v) for v in env.home_joint_pos),
        joint_pos_limits_rad=tuple((float(lo), float(hi)) for lo, hi in env.joint_limits),
        kp_nm_per_rad=tuple(spec.drives[j].kp_nm_per_rad for j in joints),
        kd_nms_per_rad=tuple(spec.drives[j].kd_nms_per_rad for j in joints),
        actuator_model=spec.actuator_model,
        home_targets=spec.home_targets,
        dc_motors={
            j: {
                "stall_torque_nm": spec.drives[j].motor.stall_torque_nm,
                "continuous_torque_nm": spec.drives[j].motor.continuous_torque_nm,
                # JSON has no infinity: null is a torque-limited drive (no speed cap).
                "no_load_speed_rad_s": spec.drives[j].motor.no_load_speed_rad_s
                if spec.drives[j].motor.speed_capped
                else None,
            }
            for j in joints
        },
        timing=env.timing,
        physics_dt_s=env.sim.physics_dt_s,
        action_joints=tuple(env.action_joint_names),
        action_scale_rad=tuple(float(v) for v in scale),
        hand_joints=tuple(spec.hand_joints),
        hand_open_pos_rad=tuple(float(v) for v in env.hand_open_pos),
        max_sensor_latency_s=longest_latency_s(cfg.robot_variation.obs_latency_s, env.sim.physics_dt_s),
        max_actuation_latency_s=longest_latency_s(cfg.robot_variation.action_latency_s, env.sim.physics_dt_s),
        compensates_latency=cfg.compensate_latency,
        foot_names=tuple(spec.foot_geoms),
        observation_dim=int(layout["dim"]),
        observation_terms=tuple(ObservationTerm(**t) for t in layout["terms"]),
        displacement_samples_m=tuple(float(v) for v in samples),
        privileged_noise_blend=policy.difficulty.privileged_noise_blend,
        command_convention=_COMMAND_CONVENTION,
        onnx_file=ONNX_FILE,
        torchscript_file=TORCHSCRIPT_FILE,
        onnx_inputs=("obs", "h_in") if recurrent else ("obs",),
        onnx_outputs=("actions", "h_out") if recurrent else ("actions",),
        recurrent=recurrent,
        trained_difficulty=policy.difficulty,
        base_height_range_m=tuple(cfg.base_height_range_m or spec.base_height_range_m),
        policy_sha256=policy_fingerprint(policy),
        onnx_sha256="0" * 64,  # the file's, once written
    )


def _onnx_wrapper(actor: torch.nn.Module) -> torch.nn.Module:
    """rsl_rl's ONNX wrapper of ``actor``: rsl-rl-lib ≤ 5.5.1 takes ``as_onnx(verbose)``, 5.5.2
    dropped the argument."""
    if "verbose" in inspect.signature(actor.as_onnx).parameters:
        return actor.as_onnx(verbose=False)
    return actor.as_onnx()


def _write_onnx(actor: torch.nn.Module, path: Path, recurrent: bool) -> None:
    model = _onnx_wrapper(actor)
    model.to("cpu").eval()
    inputs = model.get_dummy_inputs()
    names_in, names_out = model.input_names, model.output_names
    if recurrent:

        class _Gru(torch.nn.Module):  # drop rsl_rl's None third output (no LSTM cell state)
            def __init__(self, inner: torch.nn.Module) -> None:
                super().__init__()
                self.inner = inner

            def forward(self, obs: torch.Tensor, h_in: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
                out, h, _ = self.inner(obs, h_in)
                return out, h

        model, names_out = _Gru(model).eval(), ["actions", "h_out"]
    tmp = path.with_name(path.name + ".tmp")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            model,
            inputs,
            str(tmp),
            opset_version=18,
            input_names=names_in,
            output_names=names_out,
            external_data=False,
            verbose=False,
        )
    tmp.replace(path)


def _reference_actions(policy: Policy, sequences: np.ndarray) -> np.ndarray:
    """The torch policy's actions on each observation sequence, one step at a time (memory reset per sequence)."""
    actor = policy.actor
    out = []
    with torch.inference_mode():
        for seq in sequences:
            actor.reset()
            acts = [actor(TensorDict({"policy": torch.from_numpy(o[None])}, batch_size=[1])).numpy()[0] for o in seq]
            out.append(np.stack(acts))
    return np.stack(out)


def _run_sequences(step, reset, sequences: np.ndarray) -> np.ndarray:
    out = []
    for seq in sequences:
        reset()
        out.append(np.stack([np.asarray(step(o), dtype=np.float32).reshape(-1) for o in seq]))
    return np.stack(out)


def verify_export(
    directory: str | Path, observations: np.ndarray, reference_actions: np.ndarray
) -> tuple[float, float]:
    """Max |action − reference| of the ONNX (ONNX Runtime) and TorchScript files on observation sequences (E, T, D)."""
    from throwlab.deploy.contract import load_contract
    from throwlab.deploy.runtime import OnnxPolicy

    directory = Path(directory)
    contract = load_contract(directory)
    onnx = OnnxPolicy(directory / contract.onnx_file, contract)
    got_onnx = _run_sequences(onnx, onnx.reset, observations)
    jit = torch.jit.load(str(directory / contract.torchscript_file))

    def jit_step(o: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return jit(torch.from_numpy(o[None])).numpy()

    got_jit = _run_sequences(jit_step, jit.reset, observations)
    return float(np.abs(got_onnx - reference_actions).max()), float(np.abs(got_jit - reference_actions).max())


def export_policy(
    policy_name_or_path: str | Path | Policy,
    out_dir: str | Path,
    *,
    seed: int = 30_000,
    tolerance: float = 1e-5,
) -> ExportResult:
    """Write ``policy.onnx``, ``policy.jit.pt``, ``metadata.json`` and ``reference.npz`` to ``out_dir``."""
    policy = policy_name_or_path if isinstance(policy_name_or_path, Policy) else load_policy(policy_name_or_path)
    privileged = [t["name"] for t in policy.observation_layouts["policy"]["terms"] if t["name"] in PRIVILEGED_TERMS]
    if privileged:
        raise ValueError(
            f"the policy observes {', '.join(privileged)}, which only a simulator knows (a teacher): "
            "it cannot run on a robot, so it is not exported"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    samples = displacement_distribution(policy).numpy()
    sequences = _observation_sequences(policy, num_envs=4, seed=seed)
    recurrent = hasattr(policy.actor, "rnn")
    actor_cfg = policy.actor_cfg
    if recurrent:
        rnn = policy.actor.rnn.rnn
        actor_cfg = {
            "class_name": "RNNModel",
            "rnn_type": "gru",
            "rnn_num_layers": rnn.num_layers,
            "rnn_hidden_dim": rnn.hidden_size,
        }
    env = ThrowEnv(dataclasses.replace(policy.env_cfg, num_envs=1))
    contract = _contract(policy, env, samples, actor_cfg)
    _write_onnx(policy.actor, out / ONNX_FILE, recurrent)
    contract = dataclasses.replace(contract, onnx_sha256=hashlib.sha256((out / ONNX_FILE).read_bytes()).hexdigest())
    jit = torch.jit.script(policy.actor.as_jit())
    jit.save(str(out / TORCHSCRIPT_FILE))
    contract.save(out)

    observations = sequences
    reference = _reference_actions(policy, observations)
    np.savez_compressed(out / REFERENCE_FILE, observations=observations, actions=reference)
    diff_onnx, diff_jit = verify_export(out, observations, reference)
    if not (diff_onnx <= tolerance and diff_jit <= tolerance):
        raise RuntimeError(
            f"export check failed: ONNX differs from torch by {diff_onnx:.2e}, TorchScript by {diff_jit:.2e} "
            f"(tolerance {tolerance:.0e})"
        )
    return ExportResult(out, contract, diff_onnx, diff_jit, int(observations.shape[0] * observations.shape[1]))
