"""throwlab: whole-body throwing policies for legged manipulators.

``import throwlab`` registers the throwing env with Gymnasium (its ``register_envs`` convention),
by name only, so that nothing of the env (torch, MuJoCo) is imported until it is made:

```python
import gymnasium as gym
import throwlab

gym.register_envs(throwlab)
env = gym.make("throwlab/Throw-v0", robot="humanoid", task="general")
```
"""

from __future__ import annotations

GYMNASIUM_ENV_ID = "throwlab/Throw-v0"
"""The throwing env's Gymnasium id (:mod:`throwlab.gymnasium_env`)."""


def _register_gymnasium_env() -> None:
    """Register :data:`GYMNASIUM_ENV_ID` with its entry points as strings (imported by
    ``gymnasium.make``); nothing where Gymnasium is not installed or the id is registered."""
    try:
        import gymnasium
    except ImportError:
        return
    if GYMNASIUM_ENV_ID not in gymnasium.registry:
        gymnasium.register(
            GYMNASIUM_ENV_ID,
            entry_point="throwlab.gymnasium_env:ThrowGymEnv",
            vector_entry_point="throwlab.gymnasium_env:ThrowVectorEnv",
            disable_env_checker=False,
        )


_register_gymnasium_env()
