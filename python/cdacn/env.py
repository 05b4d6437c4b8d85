"""cdacn's environments behind Gymnasium's API (docs/python.md).

``make(name, observation="state"|"pixels", render_mode=None, frames=4, actions="unit",
**settings)`` returns an environment whose reset/step/render/close, spaces, metadata and spec
are Gymnasium's. The physics, the frame stack and the RNG are the C++ ones the trainer uses
(cdacn._envs). ``GymnasiumEnv`` is the registered ids' entry point (gymnasium.make), whose time
limit is Gymnasium's TimeLimit wrapper's. Both copy and pickle with their whole state.
"""
from __future__ import annotations

import dataclasses
import json
import numbers
import re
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


def _parse_env_id(env_id: str) -> tuple[str | None, str, int | None]:
    """Gymnasium's parse_env_id: "ns/Name-v3" -> ("ns", "Name", 3)."""
    match = re.fullmatch(
        r"(?:(?P<namespace>[\w:-]+)/)?(?:(?P<name>[\w:.-]+?))(?:-v(?P<version>\d+))?", env_id)
    if not match:
        raise ValueError(f"malformed environment id {env_id!r} (namespace/Name-vN)")
    version = match.group("version")
    return match.group("namespace"), match.group("name"), int(version) if version else None


@dataclasses.dataclass
class EnvSpec:
    """Gymnasium 1.x's EnvSpec, field for field, for machines without gymnasium."""

    id: str
    entry_point: Any = None
    reward_threshold: float | None = None
    nondeterministic: bool = False
    max_episode_steps: int | None = None
    order_enforce: bool = True
    disable_env_checker: bool = False
    kwargs: dict = dataclasses.field(default_factory=dict)
    namespace: str | None = dataclasses.field(init=False)
    name: str = dataclasses.field(init=False)
    version: int | None = dataclasses.field(init=False)
    additional_wrappers: tuple = dataclasses.field(default_factory=tuple)
    vector_entry_point: Any = None

    def __post_init__(self) -> None:
        self.namespace, self.name, self.version = _parse_env_id(self.id)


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


# actions="torque": the setting that turns a unit action a in [-1, 1] into the torque the
# physics applies (torque = setting * a); the action space is then Box(-setting, setting) and
# an action x is given to the physics as x / setting (exact for a power of two, as pendulum's 2).
TORQUE_SETTINGS = {"pendulum": "max_torque", "acrobot": "torque_scale",
                   "acrobot-gymnasium": "torque_scale"}
ACTIONS = ("unit", "torque")
# The registered ids' keyword arguments beyond the name: cdacn/Pendulum-v1 takes Pendulum-v1's
# actions (torques in [-2, 2]), so that a policy for gymnasium's Pendulum-v1 behaves the same.
GYMNASIUM_KWARGS = {"pendulum": {"actions": "torque"}}
GYMNASIUM_ENTRY_POINT = "cdacn:GymnasiumEnv"
GYMNASIUM_VECTOR_ENTRY_POINT = "cdacn.vector:VectorEnv"


def action_scale(name: str, config: dict, actions: str) -> float:
    """1 for actions="unit"; the torque setting's value for actions="torque"."""
    if actions not in ACTIONS:
        raise ValueError(f"actions must be one of {list(ACTIONS)} (got {actions!r})")
    if actions == "unit":
        return 1.0
    key = TORQUE_SETTINGS.get(name)
    if key is None:
        raise ValueError(f"actions='torque': {name} has no torque to act with (only "
                         f"{sorted(TORQUE_SETTINGS)} do)")
    return float(config[key])


def unit_actions(action, scale: float):
    """``action / scale`` for real arrays; anything else goes to the native side as it is, to
    be refused there with its message (bools, strings, objects)."""
    if scale == 1.0:
        return action
    a = np.asarray(action)
    if a.dtype.kind in "fiu":
        return a.astype(np.float64) / scale
    return action


def split_limit(settings: dict) -> tuple[dict, bool]:
    """(settings, no_limit): max_episode_steps=None or -1 means no time limit; it is taken out
    of the settings (the native setting takes 1 to 10**9)."""
    value = settings.get("max_episode_steps", 0)
    unlimited = value is None or (isinstance(value, numbers.Integral)
                                  and not isinstance(value, (bool, np.bool_)) and value == -1)
    if not unlimited:
        return settings, False
    return {k: v for k, v in settings.items() if k != "max_episode_steps"}, True


def spaces_of(spec: dict, observation: str, frames: int, scale: float = 1.0):
    """(observation_space, action_space) of one environment."""
    if observation == "pixels":
        obs_space = box(0, 255, (frames, 84, 84), np.uint8)
    else:
        low = np.asarray(spec["observation_low"], dtype=np.float32)
        high = np.asarray(spec["observation_high"], dtype=np.float32)
        obs_space = box(low, high, low.shape, np.float32)
    action_space = box(-scale, scale, (spec["action_dim"],), np.float32)
    return obs_space, action_space


def gymnasium_id(name: str) -> str:
    return GYMNASIUM_IDS.get(name, f"cdacn/{name}-v0")


def make_spec(gid: str, entry_point: str, max_episode_steps: int | None, kwargs: dict):
    """Gymnasium's EnvSpec where gymnasium is importable, cdacn's otherwise."""
    cls = _gymnasium.envs.registration.EnvSpec if _gymnasium is not None else EnvSpec
    return cls(id=gid, entry_point=entry_point, max_episode_steps=max_episode_steps,
               kwargs=kwargs, vector_entry_point=GYMNASIUM_VECTOR_ENTRY_POINT)


class _FallbackEnv:
    """What gymnasium.Env gives, for machines without gymnasium: unwrapped, ``with env:``,
    np_random (seeded by ``reset(seed=...)``) and np_random_seed."""

    metadata: dict = {}
    render_mode = None
    spec = None
    _np_random = None
    _np_random_seed = None

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._np_random = np.random.default_rng(seed)
            self._np_random_seed = int(seed)

    @property
    def np_random(self) -> np.random.Generator:
        if self._np_random is None:
            self._np_random_seed = int(np.random.SeedSequence().entropy)
            self._np_random = np.random.default_rng(self._np_random_seed)
        return self._np_random

    @property
    def np_random_seed(self) -> int:
        if self._np_random_seed is None:
            self.np_random  # noqa: B018 - draws a seed, as Gymnasium's does
        return self._np_random_seed

    @property
    def unwrapped(self):
        return self

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *args):
        self.close()
        return False


_Base = _gymnasium.Env if _gymnasium is not None else _FallbackEnv


class CdacnEnv(_Base):
    """One cdacn environment with Gymnasium's API. Build it with ``cdacn.make``."""

    # Class-level, for gymnasium.make (it reads the entry point's render modes to add its
    # rgb_array_list and human wrappers); each instance has its own render_fps (1 / dt).
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 20.0}
    _entry_point = "cdacn:make"
    _native_time_limit = True  # the environment truncates at its max_episode_steps setting

    def __init__(self, name: str, observation: str = "state", render_mode: str | None = None,
                 frames: int = 4, actions: str = "unit", **settings):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be None or one of {RENDER_MODES} (got {render_mode!r}); "
                "gymnasium.make(id, render_mode=...) adds 'rgb_array_list' and 'human'")
        integer_argument("frames", frames)
        native_settings, no_limit = split_limit(settings)
        self._native = _envs.NativeEnv(str(name), str(observation), int(frames),
                                       settings_list(native_settings))
        spec = self._native.spec()
        self.name = spec["name"]
        self.observation_type = observation
        self.config = json.loads(spec["config"])
        self.actions = actions
        self.action_scale = action_scale(self.name, self.config, actions)
        self.observation_space, self.action_space = spaces_of(spec, observation, frames,
                                                              self.action_scale)
        self.metadata = {"render_modes": list(RENDER_MODES), "render_fps": render_fps(self.config)}
        self.render_mode = render_mode
        if no_limit or (not self._native_time_limit and "max_episode_steps" not in settings):
            self._native.time_limit = 0
        self.max_episode_steps = self._native.time_limit or None
        self.physical_state_names = tuple(spec["physical_state_names"])
        self.observation_names = tuple(spec["observation_names"])
        kwargs = {"name": self.name, "observation": observation, "frames": int(frames)}
        if actions != "unit":
            kwargs["actions"] = actions
        if render_mode is not None:
            kwargs["render_mode"] = render_mode
        kwargs.update(settings)
        self.spec = make_spec(gymnasium_id(self.name), self._entry_point, self.max_episode_steps,
                              kwargs)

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
        if seed is not None and not isinstance(seed, bool):
            try:
                super().reset(seed=int(seed))  # seeds np_random too
            except Exception:  # noqa: BLE001 - gymnasium.error.Error for a negative seed
                pass  # the native reset below gives the error
        obs = self._native.reset(seed)
        if options and _STATE_OPTION in options:
            self._native.set_physical_state(options[_STATE_OPTION])
            obs = self._native.observation()
        return obs, {}

    def step(self, action):
        """``(obs, reward, terminated, truncated, info)``; actions are clipped to the action
        space ([-1, 1], or the torque range with actions="torque")."""
        if self.action_scale == 1.0:
            return self._native.step(action)
        return self._native.step(unit_actions(action, self.action_scale))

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

    def __repr__(self) -> str:
        return f"<CdacnEnv {self.name} ({self.observation_type})>"


class GymnasiumEnv(CdacnEnv):
    """The registered ids' entry point (``gymnasium.make("cdacn/Acrobot-v0")``). As CdacnEnv,
    except that without ``max_episode_steps`` among its settings it has no time limit of its
    own: gymnasium.make's TimeLimit wrapper truncates (at the spec's max_episode_steps, the
    environment's own limit, or at the ``max_episode_steps`` given to gymnasium.make)."""

    _entry_point = GYMNASIUM_ENTRY_POINT
    _native_time_limit = False


def make(name: str, observation: str = "state", render_mode: str | None = None, frames: int = 4,
         actions: str = "unit", **settings) -> CdacnEnv:
    """Builds environment ``name`` (see ``cdacn.envs()``) with its preset configuration and the
    given settings (every setting of ``cdacn envs``, as keywords). Unknown names or settings and
    out-of-range values raise ValueError with the CLI's message."""
    return CdacnEnv(name, observation=observation, render_mode=render_mode, frames=frames,
                    actions=actions, **settings)


# gymnasium.make(spec) of a cdacn.make environment calls make: its render modes, for
# gymnasium.make's render wrappers.
make.metadata = CdacnEnv.metadata


def envs() -> list[dict]:
    """The registered environments: name, description and one line per setting."""
    return _envs.registered()


def register_with_gymnasium() -> list[str]:
    """Registers every environment under its Gymnasium id (entry point GymnasiumEnv, vector
    entry point cdacn.vector.VectorEnv, max_episode_steps the environment's own limit); returns
    the ids (none without gymnasium). Called on ``import cdacn``."""
    if _gymnasium is None:
        return []
    ids = []
    for info in _envs.registered():
        name = info["name"]
        gid = gymnasium_id(name)
        if gid not in _gymnasium.registry:
            limit = int(_envs.spec(name, [])["max_episode_steps"])
            _gymnasium.register(id=gid, entry_point=GYMNASIUM_ENTRY_POINT,
                                vector_entry_point=GYMNASIUM_VECTOR_ENTRY_POINT,
                                max_episode_steps=limit if limit > 0 else None,
                                kwargs={"name": name, **GYMNASIUM_KWARGS.get(name, {})})
        ids.append(gid)
    return ids
