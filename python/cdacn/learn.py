"""Training and trained policies from Python (docs/python.md).

``cdacn.train`` runs the trainer ``cdacn train`` runs, in this process, with the GIL released:
the same config gives the same metrics.csv. ``cdacn.Policy.load(run_dir)`` is a finished run's
greedy policy pi(s) for any Gymnasium loop; ``read_metrics``/``read_episodes`` read its logs.
LibTorch is loaded on first use (``import cdacn`` alone stays fast).
"""
from __future__ import annotations

import csv
import dataclasses
import os
from typing import Any, Callable

import numpy as np

from . import _envs
from .env import make, setting_text

# Counts are integers: metrics.csv's from its column table (cdacn._envs.metrics_columns, the
# table the C++ writer prints from), episodes.csv's two by name.
_INTEGER_COLUMNS = {c["name"] for c in _envs.metrics_columns() if c["integer"]} | {"episode",
                                                                                  "length"}


def metrics_columns() -> list[str]:
    """metrics.csv's column names in file order: the keys of read_metrics' rows and of a
    training callback's dicts (which also have wall_seconds, from timing.csv)."""
    return [c["name"] for c in _envs.metrics_columns()]


def _native():
    from . import _learn  # LibTorch: loaded here, not on import cdacn
    return _learn


def _overrides(overrides: dict | None) -> list[tuple[str, str]]:
    if overrides is None:
        return []
    if not isinstance(overrides, dict):
        raise ValueError(f"overrides must be a dict of 'section.key': value (got {type(overrides).__name__})")
    return [(str(k), setting_text(str(k), v)) for k, v in overrides.items()]


def _path(p, what: str) -> str:
    if p is None:
        return ""
    try:
        path = os.fspath(p)
    except TypeError:
        raise ValueError(f"{what} must be a path (got {type(p).__name__})") from None
    if path in ("", b""):
        raise ValueError(f"{what} must be a path (got an empty one)")
    return path


@dataclasses.dataclass
class TrainResult:
    run_dir: str
    finished: bool          # every iteration ran; model.pt written
    iterations: int         # iterations done
    already_finished: bool  # resume found a finished run and did nothing


def train(preset: str = "quick", overrides: dict | None = None, *, out=None, config=None,
          demonstrations=None, resume=None,
          callback: Callable[[dict], Any] | None = None) -> TrainResult:
    """Trains like ``cdacn train --preset P --config C --set k=v ... --out OUT`` and returns when
    the run is finished. ``callback(row)`` gets each metrics row (a dict with metrics.csv's
    columns) as it is written; an exception it raises stops the run with a checkpoint and is
    re-raised. Ctrl-C does the same (KeyboardInterrupt, after the checkpoint is written).
    ``resume=RUN_DIR`` continues a stopped run (the other arguments must be left out)."""
    if callback is not None and not callable(callback):
        raise ValueError("callback must be callable (it gets each metrics row as a dict)")
    if resume is not None:
        if overrides or config is not None or out is not None or demonstrations is not None \
                or preset != "quick":
            raise ValueError("resume= continues a run with its own config: give no preset, "
                             "overrides, config, demonstrations or out")
        run_dir = _path(resume, "resume")
    else:
        if out is None:
            raise ValueError("out= is required: the run directory (it must not exist or be empty)")
        run_dir = _path(out, "out")
    ov = _overrides(overrides)
    if demonstrations is not None:
        ov.append(("run.demonstrations", _path(demonstrations, "demonstrations")))
    try:
        r = _native().train(str(preset), _path(config, "config"), ov,
                            "" if resume is not None else run_dir,
                            run_dir if resume is not None else "", callback)
    except KeyboardInterrupt as e:
        e.add_note(f"cdacn.train: checkpoint written in {run_dir}; continue with "
                   f"cdacn.train(resume={run_dir!r})")
        raise
    return TrainResult(run_dir=run_dir, finished=r["finished"], iterations=r["iterations"],
                       already_finished=r["already_finished"])


def resolved_config(preset: str = "quick", overrides: dict | None = None, *, config=None) -> str:
    """The config a run would record (config.toml's text), without running it."""
    return _native().resolved_config(str(preset), _path(config, "config"), _overrides(overrides))


def presets() -> list[str]:
    return list(_native().preset_names())


class Policy:
    """A finished run's greedy policy: ``policy(obs) -> action`` (float32, in [-1, 1])."""

    def __init__(self, native):
        self._native = native
        self.env = native.env
        self.observation = native.observation
        self.frames = native.frames
        self.env_settings = dict(native.env_settings)
        self.variant = native.variant
        self.config = native.config_toml

    @classmethod
    def load(cls, run_dir) -> "Policy":
        """Loads RUN_DIR/model.pt after checking it against model.pt.sha256 and config.toml.
        FileNotFoundError if RUN_DIR, its config.toml or its model.pt does not exist (as
        read_metrics)."""
        path = _path(run_dir, "run_dir")
        if not os.path.isdir(path):
            raise FileNotFoundError(f"run directory '{path}' does not exist")
        for name in ("config.toml", "model.pt"):
            if not os.path.isfile(os.path.join(path, name)):
                raise FileNotFoundError(f"no {name} in '{path}' (not a finished run?)")
        return cls(_native().NativePolicy(path))

    def __call__(self, obs) -> np.ndarray:
        """pi(obs): obs one observation ((D,) floats or (k, 84, 84) uint8) or a batch."""
        return self._native.evaluate(obs)[0]

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Stable-Baselines3's ``predict``: ``(action, state)``, the action pi(observation) for
        one observation or a batch (as ``policy(obs)``), and ``state`` given back as it came
        (the policy has no recurrent state). The policy is deterministic, so ``deterministic``
        changes nothing (as for SB3's TD3 and DDPG); ``episode_start`` is unused."""
        return self(observation), state

    def value(self, obs) -> np.ndarray:
        """The critic's Q(obs, pi(obs))."""
        return self._native.evaluate(obs)[1]

    def make_env(self, render_mode: str | None = None):
        """The environment this policy was trained on (same settings and observation)."""
        return make(self.env, observation=self.observation, render_mode=render_mode,
                    frames=self.frames, **self.env_settings)

    def __repr__(self) -> str:
        return f"<cdacn Policy {self.variant} on {self.env} ({self.observation})>"


def _read_rows(run_dir, name: str) -> list[dict]:
    path = os.path.join(_path(run_dir, "run_dir"), name)
    if not os.path.isdir(_path(run_dir, "run_dir")):
        raise FileNotFoundError(f"run directory '{run_dir}' does not exist")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no {name} in '{run_dir}' (not a run directory?)")
    rows = []
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        for n, raw in enumerate(reader, start=2):
            row = {}
            for key, text in raw.items():
                if key is None or text is None:
                    raise ValueError(f"{path}:{n}: the row has {len(raw)} fields, not the header's")
                try:
                    row[key] = int(text) if key in _INTEGER_COLUMNS else float(text)
                except ValueError:
                    raise ValueError(f"{path}:{n}: {key} = {text!r} is not a number") from None
            rows.append(row)
    return rows


def read_metrics(run_dir) -> list[dict]:
    """metrics.csv's rows (one per evaluation) as dicts; 'nan' cells are float('nan')."""
    return _read_rows(run_dir, "metrics.csv")


def read_episodes(run_dir) -> list[dict]:
    """episodes.csv's rows (one per training episode) as dicts."""
    return _read_rows(run_dir, "episodes.csv")


__all__ = ["train", "resolved_config", "presets", "Policy", "TrainResult", "read_metrics",
           "read_episodes", "metrics_columns"]
