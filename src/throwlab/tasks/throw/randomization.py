"""Domain randomisation (paper Table II): pure samplers over one explicit generator."""

from __future__ import annotations

import numpy as np
import torch


def uniform(
    shape: tuple[int, ...],
    half_width: float | torch.Tensor,
    generator: torch.Generator,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """U(−h, h) samples of ``shape``; ``half_width`` may broadcast along the last dimension."""
    u = torch.rand(shape, generator=generator, dtype=dtype)
    return (2.0 * u - 1.0) * half_width


def joint_init_offsets(
    num: int, throwing_arm_mask: torch.Tensor, arm_rad: float, other_rad: float, generator: torch.Generator
) -> torch.Tensor:
    """(num, J) initial joint offsets (rad): U(±arm_rad) on throwing-arm joints, U(±other_rad) elsewhere."""
    half = torch.where(throwing_arm_mask, arm_rad, other_rad).to(torch.float64)
    return uniform((num, throwing_arm_mask.numel()), half, generator, torch.float64)


def release_delay_offsets(num: int, max_steps: int, generator: torch.Generator) -> torch.Tensor:
    """(num,) long: offsets of the hand's opening delay in control steps, uniform over the integers
    in [−max_steps, max_steps]."""
    return torch.randint(-max_steps, max_steps + 1, (num,), generator=generator)


def base_masses(num: int, nominal_kg: float, half_width_kg: float, generator: torch.Generator) -> torch.Tensor:
    """(num,) base masses (kg): nominal + U(±half_width)."""
    return nominal_kg + uniform((num,), half_width_kg, generator, torch.float64)


class NoiseSource:
    """Fast U(−1, 1) noise for observations, seeded from the env's generator.

    On the CPU, torch's Mersenne twister costs ~6 ns per number (≈0.25 ms for one step's noise at
    1024 envs, a tenth of the env's own work); NumPy's PCG64 is several times faster. Other
    devices draw with torch on the device.
    """

    def __init__(self, generator: torch.Generator, device: torch.device) -> None:
        self.device = torch.device(device)
        seed = int(torch.randint(0, 2**62, (1,), generator=generator))
        if self.device.type == "cpu":
            self._np = np.random.default_rng(seed)
        else:
            self._torch = torch.Generator(device=self.device).manual_seed(seed)

    def uniform_pm1(self, shape: tuple[int, ...]) -> torch.Tensor:
        """float32 samples of U(−1, 1)."""
        if self.device.type == "cpu":
            u = self._np.random(shape, dtype=np.float32)
            return torch.from_numpy(u).mul_(2.0).sub_(1.0)
        return torch.rand(shape, generator=self._torch, device=self.device).mul_(2.0).sub_(1.0)

    def get_state(self):
        """The generator state (for checkpoints)."""
        return self._np.bit_generator.state if self.device.type == "cpu" else self._torch.get_state()

    def set_state(self, state) -> None:
        if self.device.type == "cpu":
            self._np.bit_generator.state = state
        else:
            self._torch.set_state(state)
