"""N cdacn environments stepped in C++ across threads (the GIL released), with Gymnasium's
vector API: ``cdacn.vector.make(name, num_envs, threads=1, ...)`` (docs/python.md).

Autoreset: ``autoreset_mode="next_step"`` (the default, as in Gymnasium 1.x): the step after an
episode ends resets that environment and returns its first observation with reward 0 and both
flags false. ``"same_step"``: the ending step resets at once and returns the new episode's first
observation, the last one in ``infos["final_obs"]`` (an object array, None where no episode
ended; ``infos["_final_obs"]`` is the mask).

Seeding: ``reset(seed=s)`` seeds environment i with s + i; a list gives each its own; None lets
each continue its generator (the first reset draws from the OS).
"""
from __future__ import annotations

import json
import numbers

from . import _envs
from .env import RENDER_MODES, integer_argument, render_fps, settings_list, spaces_of
from .spaces import _gymnasium, batch

AUTORESET_MODES = ("next_step", "same_step")

_Base = _gymnasium.vector.VectorEnv if _gymnasium is not None else object


def _autoreset_metadata(mode: str):
    if _gymnasium is not None and hasattr(_gymnasium.vector, "AutoresetMode"):
        return getattr(_gymnasium.vector.AutoresetMode, mode.upper())
    return mode


class VectorEnv(_Base):
    """``num_envs`` copies of one environment, stepped together."""

    def __init__(self, name: str, num_envs: int, threads: int = 1, observation: str = "state",
                 frames: int = 4, autoreset_mode: str = "next_step",
                 render_mode: str | None = None, **settings):
        for key, value in (("num_envs", num_envs), ("threads", threads), ("frames", frames)):
            integer_argument(key, value)
        if autoreset_mode not in AUTORESET_MODES:
            raise ValueError(
                f"autoreset_mode must be one of {list(AUTORESET_MODES)} (got {autoreset_mode!r})")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {RENDER_MODES} (got {render_mode!r})")
        self._native = _envs.NativeVectorEnv(str(name), int(num_envs), str(observation),
                                             int(frames), settings_list(settings), int(threads),
                                             autoreset_mode)
        spec = self._native.spec()
        self.name = spec["name"]
        self.num_envs = int(num_envs)
        self.threads = int(threads)
        self.observation_type = observation
        self.autoreset_mode = autoreset_mode
        self.render_mode = render_mode
        self.config = json.loads(spec["config"])
        self.single_observation_space, self.single_action_space = spaces_of(spec, observation,
                                                                            frames)
        self.observation_space = batch(self.single_observation_space, self.num_envs)
        self.action_space = batch(self.single_action_space, self.num_envs)
        self.metadata = {
            "autoreset_mode": _autoreset_metadata(autoreset_mode),
            "render_modes": list(RENDER_MODES),
            "render_fps": render_fps(self.config),
        }
        self.spec = None
        self.closed = False

    def reset(self, *, seed=None, options: dict | None = None):
        if options:
            raise ValueError("reset options are not supported by the vector env (got "
                             f"{sorted(options) if isinstance(options, dict) else options!r})")
        return self._native.reset(seed), {}

    def step(self, actions):
        """``(obs, rewards, terminations, truncations, infos)``, each batched over num_envs."""
        return self._native.step(actions)

    def render(self):
        if self.render_mode is None:
            return None
        return self._native.render_rgb()

    def close(self, **kwargs):
        self._native.close()
        self.closed = True

    def __repr__(self) -> str:
        return (f"<cdacn VectorEnv {self.name} ({self.observation_type}) x{self.num_envs}, "
                f"{self.threads} thread(s), {self.autoreset_mode}>")


def make(name: str, num_envs: int, threads: int = 1, observation: str = "state",
         frames: int = 4, autoreset_mode: str = "next_step", render_mode: str | None = None,
         **settings) -> VectorEnv:
    """``num_envs`` environments ``name`` with the given settings, stepped on ``threads``
    threads (results do not depend on the thread count)."""
    return VectorEnv(name, num_envs, threads=threads, observation=observation, frames=frames,
                     autoreset_mode=autoreset_mode, render_mode=render_mode, **settings)
