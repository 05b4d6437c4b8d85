"""N cdacn environments stepped in C++ across threads (the GIL released), with Gymnasium's
vector API: ``cdacn.vector.make(name, num_envs, threads=1, ...)`` (docs/python.md).

Autoreset (``autoreset_mode``, cdacn's spelling or Gymnasium's ``AutoresetMode``):
``"next_step"`` (the default, as in Gymnasium 1.x): the step after an episode ends resets that
environment and returns its first observation with reward 0 and both flags false.
``"same_step"``: the ending step resets at once and returns the new episode's first
observation, the last one in ``infos["final_obs"]`` (an object array, None where no episode
ended; ``infos["_final_obs"]`` is the mask) and ``infos["final_info"]`` (the ending steps'
infos in Gymnasium's vector-info layout, with ``infos["_final_info"]``). ``"disabled"``: no
autoreset; ``reset(options={"reset_mask": mask})`` resets the chosen environments, and a step
while an ended one was not reset is a RuntimeError.

Seeding: ``reset(seed=s)`` seeds environment i with s + i; a list gives each its own; None lets
each continue its generator (the first reset draws from the OS).
"""
from __future__ import annotations

import json
import numbers

import numpy as np

from . import _envs
from .env import (RENDER_MODES, _FallbackEnv, action_scale, integer_argument, render_fps,
                  settings_list, spaces_of, split_limit, unit_actions)
from .spaces import _gymnasium, batch

AUTORESET_MODES = ("next_step", "same_step", "disabled")
# Gymnasium's AutoresetMode values ("NextStep", ...) and names ("NEXT_STEP", ...) alike.
_GYMNASIUM_SPELLINGS = {"nextstep": "next_step", "samestep": "same_step", "disabled": "disabled"}


def autoreset_name(mode) -> str:
    """cdacn's spelling of an autoreset mode: "next_step", "same_step" or "disabled", from it,
    from Gymnasium's AutoresetMode or from its value ("SameStep")."""
    if _gymnasium is not None and isinstance(mode, _gymnasium.vector.AutoresetMode):
        mode = mode.value
    if isinstance(mode, str):
        if mode in AUTORESET_MODES:
            return mode
        key = mode.replace("_", "").lower()
        if key in _GYMNASIUM_SPELLINGS:
            return _GYMNASIUM_SPELLINGS[key]
    raise ValueError(f"autoreset_mode must be one of {list(AUTORESET_MODES)} or a "
                     f"gymnasium.vector.AutoresetMode (got {mode!r})")


def _autoreset_metadata(mode: str):
    if _gymnasium is not None and hasattr(_gymnasium.vector, "AutoresetMode"):
        return getattr(_gymnasium.vector.AutoresetMode, mode.upper())
    return mode


def reset_mask(options, num_envs: int) -> list[bool] | None:
    """The mask of ``options={"reset_mask": mask}``, checked as Gymnasium's SyncVectorEnv does
    (a numpy bool array of shape (num_envs,) with a True); None without one."""
    if options is None:
        return None
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict or None (got {type(options).__name__})")
    unknown = set(options) - {"reset_mask"}
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(map(str, unknown))} for the vector "
                         "env; known: ['reset_mask']")
    if "reset_mask" not in options:
        return None
    mask = options["reset_mask"]
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"options['reset_mask'] must be a numpy array, got {type(mask)}")
    if mask.shape != (num_envs,):
        raise ValueError(f"options['reset_mask'] must have shape ({num_envs},), got {mask.shape}")
    if mask.dtype != np.bool_:
        raise TypeError(f"options['reset_mask'] must have dtype=np.bool_, got {mask.dtype}")
    if not mask.any():
        raise ValueError("options['reset_mask'] must contain at least one True value")
    return [bool(m) for m in mask]


class _FallbackVectorEnv(_FallbackEnv):
    """What gymnasium.vector.VectorEnv gives, for machines without gymnasium (env.py's fallback:
    unwrapped, np_random and np_random_seed seeded by reset)."""

    closed = False


_Base = _gymnasium.vector.VectorEnv if _gymnasium is not None else _FallbackVectorEnv


class VectorEnv(_Base):
    """``num_envs`` copies of one environment, stepped together. Also the registered ids'
    vector entry point (``gymnasium.make_vec(id, n, vectorization_mode="vector_entry_point")``),
    which gives it the spec's ``max_episode_steps`` as a setting."""

    def __init__(self, name: str, num_envs: int, threads: int = 1, observation: str = "state",
                 frames: int = 4, autoreset_mode="next_step", render_mode: str | None = None,
                 actions: str = "unit", **settings):
        for key, value in (("num_envs", num_envs), ("threads", threads), ("frames", frames)):
            integer_argument(key, value)
        autoreset_mode = autoreset_name(autoreset_mode)
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {RENDER_MODES} (got {render_mode!r})")
        native_settings, no_limit = split_limit(settings)
        self._native = _envs.NativeVectorEnv(str(name), int(num_envs), str(observation),
                                             int(frames), settings_list(native_settings),
                                             int(threads), autoreset_mode)
        if no_limit:
            self._native.set_time_limit(0)
        spec = self._native.spec()
        self.name = spec["name"]
        self.num_envs = int(num_envs)
        self.threads = int(threads)
        self.observation_type = observation
        self.autoreset_mode = autoreset_mode
        self.render_mode = render_mode
        self.config = json.loads(spec["config"])
        self.actions = actions
        self.action_scale = action_scale(self.name, self.config, actions)
        self.single_observation_space, self.single_action_space = spaces_of(
            spec, observation, frames, self.action_scale)
        self.observation_space = batch(self.single_observation_space, self.num_envs)
        self.action_space = batch(self.single_action_space, self.num_envs)
        self.metadata = {
            "autoreset_mode": _autoreset_metadata(autoreset_mode),
            "render_modes": list(RENDER_MODES),
            "render_fps": render_fps(self.config),
        }
        self.max_episode_steps = None if no_limit else int(spec["max_episode_steps"]) or None
        self.spec = None
        self.closed = False

    def reset(self, *, seed=None, options: dict | None = None):
        """Resets every environment, or those of ``options={"reset_mask": mask}`` (the others
        keep their episodes and observation rows). ``seed``: see the module's docstring."""
        mask = reset_mask(options, self.num_envs)
        obs = self._native.reset(seed, mask or [])
        if isinstance(seed, numbers.Integral) and not isinstance(seed, (bool, np.bool_)):
            super().reset(seed=int(seed))  # np_random_seed, as Gymnasium's VectorEnv.reset sets it
        return obs, {}

    def step(self, actions):
        """``(obs, rewards, terminations, truncations, infos)``, each batched over num_envs."""
        if self.action_scale == 1.0:
            return self._native.step(actions)
        return self._native.step(unit_actions(actions, self.action_scale))

    def render(self):
        if self.render_mode is None:
            return None
        return self._native.render_rgb()

    def close(self, **kwargs):
        self._native.close()
        self.closed = True

    # ``with cdacn.vector.make(...) as venv:`` closes it (gymnasium's VectorEnv has no
    # context manager of its own).
    def __enter__(self):
        return self

    def __exit__(self, *args):
        self.close()
        return False

    def __repr__(self) -> str:
        return (f"<cdacn VectorEnv {self.name} ({self.observation_type}) x{self.num_envs}, "
                f"{self.threads} thread(s), {self.autoreset_mode}>")


def make(name: str, num_envs: int, threads: int = 1, observation: str = "state",
         frames: int = 4, autoreset_mode="next_step", render_mode: str | None = None,
         actions: str = "unit", **settings) -> VectorEnv:
    """``num_envs`` environments ``name`` with the given settings, stepped on ``threads``
    threads (results do not depend on the thread count)."""
    return VectorEnv(name, num_envs, threads=threads, observation=observation, frames=frames,
                     autoreset_mode=autoreset_mode, render_mode=render_mode, actions=actions,
                     **settings)
