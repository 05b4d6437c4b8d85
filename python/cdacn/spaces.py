"""Spaces: Gymnasium's ``Box`` when gymnasium can be imported, otherwise this small ``Box`` with
the same attributes and methods (low, high, shape, dtype, sample, contains, seed, np_random;
seed() returns the seed as Gymnasium's does).

Sampling follows Gymnasium's rules for bounded boxes: floats uniform in [low, high], integers
uniform over {low, ..., high}. Unbounded float dimensions (none of cdacn's spaces has them)
draw from a standard normal shifted into the half-line, as Gymnasium does.
"""
from __future__ import annotations

import numpy as np

try:  # gymnasium is optional: Debian 12 does not package it
    import gymnasium as _gymnasium
except ImportError:  # pragma: no cover - depends on the machine
    _gymnasium = None


class Box:
    """A box in R^n (or an integer box): ``Box(low, high, shape=None, dtype=np.float32)``."""

    def __init__(self, low, high, shape=None, dtype=np.float32, seed=None):
        self.dtype = np.dtype(dtype)
        if shape is None:
            shape = np.shape(low) if np.ndim(low) else np.shape(high)
        self.shape = tuple(int(s) for s in shape)
        self.low = np.broadcast_to(np.asarray(low, dtype=self.dtype), self.shape).copy()
        self.high = np.broadcast_to(np.asarray(high, dtype=self.dtype), self.shape).copy()
        if np.any(self.low > self.high):
            raise ValueError("Box: some low bound is above its high bound")
        self._np_random = None
        if seed is not None:
            self.seed(seed)

    @property
    def np_random(self) -> np.random.Generator:
        if self._np_random is None:
            self.seed()
        return self._np_random

    def seed(self, seed: int | None = None) -> int:
        """Seeds the generator ``sample()`` uses and returns its seed, as Gymnasium's does
        (``seed`` itself, or the one drawn from the OS for None): the same seed gives the same
        samples as Gymnasium's Box. ValueError for anything but None or an integer >= 0."""
        if seed is not None and not (isinstance(seed, int) and seed >= 0):
            raise ValueError(
                f"Box.seed: the seed must be None or a Python integer >= 0 (got {seed!r})")
        sequence = np.random.SeedSequence(seed)
        self._np_random = np.random.Generator(np.random.PCG64(sequence))
        return int(sequence.entropy)

    def is_bounded(self, manner: str = "both") -> bool:
        below = bool(np.all(np.isfinite(self.low))) if self.dtype.kind == "f" else True
        above = bool(np.all(np.isfinite(self.high))) if self.dtype.kind == "f" else True
        if manner == "both":
            return below and above
        if manner == "below":
            return below
        if manner == "above":
            return above
        raise ValueError(f"manner must be 'both', 'below' or 'above' (got {manner!r})")

    def sample(self, mask=None):
        if mask is not None:
            raise ValueError("Box.sample: masks are not supported for Box spaces")
        rng = self.np_random
        if self.dtype.kind in "iu":
            return rng.integers(self.low, self.high, endpoint=True, dtype=self.dtype)
        low = self.low.astype(np.float64)
        high = self.high.astype(np.float64)
        out = np.empty(self.shape, dtype=np.float64)
        both = np.isfinite(low) & np.isfinite(high)
        only_low = np.isfinite(low) & ~np.isfinite(high)
        only_high = ~np.isfinite(low) & np.isfinite(high)
        neither = ~np.isfinite(low) & ~np.isfinite(high)
        out[both] = rng.uniform(low[both], high[both])
        out[only_low] = low[only_low] + rng.exponential(size=only_low.sum())
        out[only_high] = high[only_high] - rng.exponential(size=only_high.sum())
        out[neither] = rng.normal(size=neither.sum())
        return out.astype(self.dtype)

    def contains(self, x) -> bool:
        if not isinstance(x, np.ndarray):
            try:
                x = np.asarray(x, dtype=self.dtype)
            except (ValueError, TypeError):
                return False
        return bool(
            np.can_cast(x.dtype, self.dtype)
            and x.shape == self.shape
            and np.all(x >= self.low)
            and np.all(x <= self.high)
        )

    def __contains__(self, x) -> bool:
        return self.contains(x)

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, Box)
            and self.shape == other.shape
            and self.dtype == other.dtype
            and np.array_equal(self.low, other.low)
            and np.array_equal(self.high, other.high)
        )

    def __repr__(self) -> str:
        low = self.low.min() if self.low.size else self.low
        high = self.high.max() if self.high.size else self.high
        return f"Box({low}, {high}, {self.shape}, {self.dtype})"


def box(low, high, shape, dtype):
    """Gymnasium's Box when gymnasium is importable, else cdacn's."""
    if _gymnasium is not None:
        return _gymnasium.spaces.Box(low=low, high=high, shape=shape, dtype=dtype)
    return Box(low, high, shape, dtype)


def batch(space, n: int):
    """The box of n stacked samples of ``space`` (Gymnasium's ``batch_space`` for a Box)."""
    shape = (n,) + tuple(space.shape)
    return box(np.broadcast_to(space.low, shape), np.broadcast_to(space.high, shape), shape,
               space.dtype)
