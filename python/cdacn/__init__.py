"""cdacn: Consolidated Deep Actor Critic Networks, from Python (docs/python.md).

    import cdacn
    env = cdacn.make("acrobot")                    # Gymnasium's API
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    venv = cdacn.vector.make("acrobot", 64, threads=2)
    result = cdacn.train("acrobot-state", {"agent.rule": "S"}, out="runs/doc", callback=print)
    policy = cdacn.Policy.load("runs/doc")
"""
from . import vector
from .env import (CdacnEnv, EnvSpec, GYMNASIUM_IDS, GymnasiumEnv, envs, make,
                  register_with_gymnasium)
from .learn import (Policy, TrainResult, metrics_columns, presets, read_episodes, read_metrics,
                    resolved_config, train)
from .spaces import Box

__version__ = "0.1.0"
__all__ = ["make", "envs", "vector", "train", "resolved_config", "presets", "Policy",
           "TrainResult", "read_metrics", "read_episodes", "metrics_columns", "Box", "CdacnEnv",
           "GymnasiumEnv", "EnvSpec", "GYMNASIUM_IDS", "register_with_gymnasium"]

register_with_gymnasium()
