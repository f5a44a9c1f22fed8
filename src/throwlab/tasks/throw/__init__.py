"""The paper's throwing task (§III) as a batched rsl_rl ``VecEnv``."""

from throwlab.curriculum import Difficulty
from throwlab.tasks.throw.cfg import (
    DomainRandomizationCfg,
    RewardWeights,
    ThrowEnvCfg,
    default_reward_weights,
)
from throwlab.tasks.throw.env import ThrowEnv

__all__ = [
    "Difficulty",
    "DomainRandomizationCfg",
    "RewardWeights",
    "ThrowEnv",
    "ThrowEnvCfg",
    "default_reward_weights",
]
