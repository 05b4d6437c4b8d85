"""cdacn's environments behind Gymnasium's API (docs/python.md).

``make(name, observation="state"|"pixels", render_mode=None, frames=4, **settings)`` returns
an environment whose reset/step/render/close, spaces, metadata and spec are Gymnasium's. The
physics, the frame stack and the RNG are the C++ ones the trainer uses (cdacn._envs).
"""
from __future__ import annotations

import dataclasses
import json
import numbers
import warnings
from typing import Any

import numpy as np

from . import _envs
from .spaces import _gymnasium, box

# Gymnasium ids (registered when gymnasium is importable: gymnasium.make("cdacn/Acrobot-v0")).
GYMNASIUM_IDS = {
    "acrobot": "cdacn/Acrobot-v0",
    "acrobot-gymnasium": "cdacn/AcrobotContinuous-v1",
    "bounce": "cdacn/Bounce-v0",
    "pendulum": "cdacn/Pendulum-v1",
}
RENDER_MODES = ["rgb_array"]
_STATE_OPTION = "state"


def setting_text(key: str, value: Any) -> str:
    """A keyword's value as the text `--set` takes: bools as true/false, numbers exactly."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, str):
        return value
    raise ValueError(
        f"{key}={value!r}: a setting is a number, a bool or a string (got {type(value).__name__})"
    )


def settings_list(settings: dict) -> list[tuple[str, str]]:
    return [(str(k), setting_text(str(k), v)) for k, v in settings.items()]


@dataclasses.dataclass
class EnvSpec:
    """What Gymnasium's EnvSpec says, for machines without gymnasium."""

    id: str
    entry_point: str = "cdacn:make"
    max_episode_steps: int | None = None
    kwargs: dict = dataclasses.field(default_factory=dict)
    reward_threshold: float | None = None
    nondeterministic: bool = False


def integer_argument(key: str, value) -> int:
    """An integer argument of the native side (a C int): ValueError naming it otherwise, before
    pybind11 would give a TypeError for one beyond its range. The native side checks the
    argument's own range."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{key} must be an integer (got {value!r})")
    if not -2**31 <= int(value) < 2**31:
        raise ValueError(f"{key} = {int(value)} is out of range")
    return int(value)


def render_fps(config: dict) -> float:
    dt = config.get("dt")
    return 1.0 / float(dt) if dt else 25.0


def spaces_of(spec: dict, observation: str, frames: int):
    """(observation_space, action_space) of one environment."""
    if observation == "pixels":
        obs_space = box(0, 255, (frames, 84, 84), np.uint8)
    else:
        low = np.asarray(spec["observation_low"], dtype=np.float32)
        high = np.asarray(spec["observation_high"], dtype=np.float32)
        obs_space = box(low, high, low.shape, np.float32)
    action_space = box(-1.0, 1.0, (spec["action_dim"],), np.float32)
    return obs_space, action_space


_Base = _gymnasium.Env if _gymnasium is not None else object


class CdacnEnv(_Base):
    """One cdacn environment with Gymnasium's API. Build it with ``cdacn.make``."""

    def __init__(self, name: str, observation: str = "state", render_mode: str | None = None,
                 frames: int = 4, **settings):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {RENDER_MODES} (got {render_mode!r})")
        integer_argument("frames", frames)
        self._native = _envs.NativeEnv(str(name), str(observation), int(frames),
                                       settings_list(settings))
        spec = self._native.spec()
        self.name = spec["name"]
        self.observation_type = observation
        self.config = json.loads(spec["config"])
        self.observation_space, self.action_space = spaces_of(spec, observation, frames)
        self.metadata = {"render_modes": list(RENDER_MODES), "render_fps": render_fps(self.config)}
        self.render_mode = render_mode
        self.max_episode_steps = int(spec["max_episode_steps"])
        self.physical_state_names = tuple(spec["physical_state_names"])
        self.observation_names = tuple(spec["observation_names"])
        kwargs = {"name": self.name, "observation": observation, "frames": int(frames), **settings}
        gid = GYMNASIUM_IDS.get(self.name, f"cdacn/{self.name}-v0")
        if _gymnasium is not None:
            self.spec = _gymnasium.envs.registration.EnvSpec(
                id=gid, entry_point="cdacn:make", kwargs=kwargs)
        else:
            self.spec = EnvSpec(id=gid, kwargs=kwargs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Starts an episode: ``seed`` reseeds the environment's RNG; without it the RNG goes on
        (the first reset without a seed draws one from the OS). ``options={"state": [...]}``
        then sets the exact physical state (``physical_state_names``)."""
        if options is not None:
            if not isinstance(options, dict):
                raise ValueError(f"options must be a dict or None (got {type(options).__name__})")
            unknown = set(options) - {_STATE_OPTION}
            if unknown:
                raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: ['state']")
        if _gymnasium is not None and seed is not None and not isinstance(seed, bool):
            try:
                super().reset(seed=int(seed))  # seeds Gymnasium's np_random too
            except (TypeError, ValueError, OverflowError):
                pass  # the native reset below gives the error
        obs = self._native.reset(seed)
        if options and _STATE_OPTION in options:
            self._native.set_physical_state(options[_STATE_OPTION])
            obs = self._native.observation()
        return obs, {}

    def step(self, action):
        """``(obs, reward, terminated, truncated, info)``; actions are clipped to [-1, 1]."""
        return self._native.step(action)

    def render(self):
        if self.render_mode is None:
            warnings.warn("render() without a render_mode: make the env with render_mode='rgb_array'",
                          stacklevel=2)
            return None
        return self._native.render_rgb()

    def close(self):
        self._native.close()

    @property
    def physical_state(self) -> np.ndarray:
        return np.asarray(self._native.physical_state(), dtype=np.float64)

    @property
    def elapsed_steps(self) -> int:
        return self._native.elapsed_steps

    if _gymnasium is None:
        @property
        def unwrapped(self):
            return self

    def __repr__(self) -> str:
        return f"<CdacnEnv {self.name} ({self.observation_type})>"


def make(name: str, observation: str = "state", render_mode: str | None = None, frames: int = 4,
         **settings) -> CdacnEnv:
    """Builds environment ``name`` (see ``cdacn.envs()``) with its preset configuration and the
    given settings (every setting of ``cdacn envs``, as keywords). Unknown names or settings and
    out-of-range values raise ValueError with the CLI's message."""
    return CdacnEnv(name, observation=observation, render_mode=render_mode, frames=frames,
                    **settings)


def envs() -> list[dict]:
    """The registered environments: name, description and one line per setting."""
    return _envs.registered()


def register_with_gymnasium() -> list[str]:
    """Registers every environment under its Gymnasium id; returns the ids (none without
    gymnasium). Called on ``import cdacn``."""
    if _gymnasium is None:
        return []
    ids = []
    for info in _envs.registered():
        gid = GYMNASIUM_IDS.get(info["name"], f"cdacn/{info['name']}-v0")
        if gid not in _gymnasium.registry:
            _gymnasium.register(id=gid, entry_point="cdacn:make", kwargs={"name": info["name"]})
        ids.append(gid)
    return ids
