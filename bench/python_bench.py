"""Steps per second seen from Python (docs/benchmarks.md, "Python"): one cdacn env (acrobot from
state, bounce from pixels) against the same env stepped in C++ alone, the vector env at
N = 1, 8, 64 on 1 and 2 threads, and the plain-Python/numpy acrobot (bench/acrobot_numpy.py,
the way Gymnasium writes Acrobot-v1). Run with the Debian interpreter after the build:

    /usr/bin/python3 bench/python_bench.py [--build build] [--seconds 2]
"""
import argparse
import os
import pathlib
import platform
import sys
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent


def rate(fn, seconds):
    """Calls fn() (which does `k` steps and returns k) for about `seconds`; steps per second."""
    fn()  # warm-up
    steps, start = 0, time.perf_counter()
    while True:
        steps += fn()
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return steps / elapsed


def stepping(env, actions):
    """A function that steps `env` through `actions` (resetting at episode ends)."""
    def run():
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return len(actions)
    return run


def single_env(cdacn, name, observation, seconds):
    env = cdacn.make(name, observation=observation)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(1000, 1))
    return rate(stepping(env, actions), seconds)


def vector_env(cdacn, n, threads, seconds):
    venv = cdacn.vector.make("acrobot", n, threads=threads)
    venv.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(50, n, 1))

    def run():
        for a in actions:
            venv.step(a)
        return len(actions) * n
    return rate(run, seconds)


def numpy_acrobot(seconds):
    sys.path.insert(0, str(HERE))
    from acrobot_numpy import NumpyAcrobot
    env = NumpyAcrobot(0)
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(200, 1))
    return rate(stepping(env, actions), seconds)


def native(cdacn, name, observation, steps):
    return steps / cdacn._envs.time_steps(name, observation, steps)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--build", default=str(HERE.parent / "build"), help="build directory")
    p.add_argument("--seconds", type=float, default=2.0, help="time per measurement")
    args = p.parse_args()
    if args.seconds <= 0:
        p.error("--seconds must be positive")
    sys.path.insert(0, str(pathlib.Path(args.build) / "python"))
    try:
        import cdacn
    except ImportError as e:
        sys.exit(f"python_bench: cannot import cdacn from {args.build}/python ({e}): build first")
    s = args.seconds
    print(f"# {platform.node()} {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, "
          f"{time.strftime('%Y-%m-%d')}")
    plain = numpy_acrobot(s)
    rows = [("plain Python/numpy acrobot (Gymnasium's way)", plain)]
    for name, obs in (("acrobot", "state"), ("bounce", "pixels")):
        py = single_env(cdacn, name, obs, s)
        c = native(cdacn, name, obs, 200_000 if obs == "state" else 20_000)
        rows.append((f"cdacn.make('{name}', '{obs}') from Python", py))
        rows.append((f"  the same env in C++ alone", c))
        print(f"# {name} {obs}: {1e6 / py:.2f} us per step from Python, {1e6 / c:.2f} us in C++:"
              f" {1e6 / py - 1e6 / c:.2f} us above the env itself")
    for n in (1, 8, 64):
        for t in (1, 2):
            rows.append((f"cdacn.vector.make('acrobot', {n}, threads={t})",
                         vector_env(cdacn, n, t, s)))
    print("| what | steps/s | vs plain Python |")
    print("| --- | ---: | ---: |")
    for what, r in rows:
        print(f"| {what} | {r:,.0f} | {r / plain:,.1f}x |")


if __name__ == "__main__":
    main()
