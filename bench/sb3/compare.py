"""cdacn beside Stable-Baselines3 on Pendulum-v1 (docs/benchmarks.md, "Beside Stable-Baselines3").

Runs, at the same budget (20,000 environment steps, one update per step, one thread each):
  - Stable-Baselines3's TD3 and DDPG on Gymnasium's own Pendulum-v1,
  - cdacn's td3 and ddpg presets (`cdacn train --preset td3|ddpg`),
  - Stable-Baselines3's TD3 on gymnasium.make("cdacn/Pendulum-v1"), unchanged (the interop),
    evaluated on Gymnasium's Pendulum-v1,
at K seeds, two runs at a time (one per core), and writes one JSON line per run and a Markdown
table (final evaluation return: mean and 95% t interval over the seeds; wall-clock per run).

Made to run in the venv that bench/sb3/run.sh makes (Stable-Baselines3 and a current PyTorch);
not part of the tests. Usage: see run.sh.
"""
from __future__ import annotations

import argparse
import concurrent.futures as futures
import csv
import json
import math
import os
import pathlib
import subprocess
import sys
import time

# Both libraries' settings for Pendulum-v1, as close to each other as Stable-Baselines3 allows
# (src/train/presets.cpp: RL Zoo's tuned Pendulum-v1 step sizes, discount and batch, the papers'
# 400-300 networks, 1,000 random steps). Departures are listed in docs/benchmarks.md.
COMMON = dict(gamma=0.98, buffer_size=200_000, learning_starts=1_000, batch_size=100,
              train_freq=1, gradient_steps=1)
T_975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
         9: 2.262}  # Student t, 97.5th percentile, by degrees of freedom


def sb3_run(kind: str, seed: int, steps: int, env_id: str) -> dict:
    """One Stable-Baselines3 run in this process (called in a worker process)."""
    import numpy as np
    import torch
    torch.set_num_threads(1)
    import gymnasium as gym
    from stable_baselines3 import DDPG, TD3
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise
    if env_id.startswith("cdacn/"):
        import cdacn  # noqa: F401  (registers the cdacn/ ids with Gymnasium)

    class PaperRatesDDPG(DDPG):
        """SB3's DDPG with the actor stepped at 1e-4, as DDPG's paper and cdacn's ddpg preset
        (SB3 has one learning rate for both optimisers)."""

        def _update_learning_rate(self, optimizers):
            super()._update_learning_rate(optimizers)
            for group in self.actor.optimizer.param_groups:
                group["lr"] = 1e-4

    env = gym.make(env_id)
    start = time.perf_counter()
    if kind == "td3":
        noise = NormalActionNoise(np.zeros(1), 0.1 * np.ones(1))
        model = TD3("MlpPolicy", env, learning_rate=1e-3, tau=0.005, action_noise=noise,
                    policy_delay=2, target_policy_noise=0.2, target_noise_clip=0.5,
                    policy_kwargs=dict(net_arch=[400, 300]), seed=seed, device="cpu", **COMMON)
    else:
        noise = OrnsteinUhlenbeckActionNoise(np.zeros(1), 0.2 * np.ones(1), theta=0.15, dt=1.0)
        model = PaperRatesDDPG("MlpPolicy", env, learning_rate=1e-3, tau=0.001,
                               action_noise=noise, policy_kwargs=dict(net_arch=[400, 300]),
                               seed=seed, device="cpu", **COMMON)
    model.learn(total_timesteps=steps)
    train_seconds = time.perf_counter() - start
    from stable_baselines3.common.monitor import Monitor
    evaluation = Monitor(gym.make("Pendulum-v1"))  # always Gymnasium's own
    evaluation.reset(seed=10_000 + seed)
    mean, std = evaluate_policy(model, evaluation, n_eval_episodes=5, deterministic=True)
    return dict(library="Stable-Baselines3", algorithm=kind.upper(), env=env_id, seed=seed,
                final_return=float(mean), wall_seconds=train_seconds,
                torch=torch.__version__)


def cdacn_run(binary: str, kind: str, seed: int, steps: int, out: pathlib.Path) -> dict:
    run_dir = out / f"cdacn-{kind}-seed{seed}"
    start = time.perf_counter()
    subprocess.run([binary, "train", "--preset", kind, "--set", f"run.seed={seed}",
                    "--set", f"run.iterations={steps}", "--set", "run.threads=1",
                    # evaluated at the start and the end only, as the SB3 runs (5 episodes)
                    "--set", f"run.eval_every={steps}",
                    "--out", str(run_dir)], check=True, stdout=subprocess.DEVNULL)
    seconds = time.perf_counter() - start
    with open(run_dir / "metrics.csv", newline="") as f:
        last = list(csv.DictReader(f))[-1]
    return dict(library="cdacn", algorithm=kind.upper(), env="cdacn pendulum", seed=seed,
                final_return=float(last["eval_return"]), wall_seconds=seconds)


def interval(values: list[float]) -> tuple[float, float]:
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, float("nan")
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    return mean, T_975.get(n - 1, 1.96) * sd / math.sqrt(n)


def table(rows: list[dict]) -> str:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["library"], r["algorithm"], r["env"]), []).append(r)
    lines = ["| library | algorithm | trained on | seeds | final return (mean ± 95% CI) "
             "| per seed | wall-clock per run, s (mean, min-max) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for (lib, alg, env), rs in sorted(groups.items()):
        rs.sort(key=lambda r: r["seed"])
        m, h = interval([r["final_return"] for r in rs])
        w = [r["wall_seconds"] for r in rs]
        per_seed = ", ".join(f"{r['final_return']:.0f}" for r in rs)
        lines.append(f"| {lib} | {alg} | {env} | {len(rs)} | {m:.1f} ± {h:.1f} | {per_seed} "
                     f"| {sum(w) / len(w):.1f} ({min(w):.1f}-{max(w):.1f}) |")
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cdacn", required=True, help="the cdacn binary")
    p.add_argument("--out", required=True, help="a new folder for the runs and results")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--jobs", type=int, default=2, help="runs at a time (one per core)")
    p.add_argument("--only", default="sb3,cdacn,interop",
                   help="comma-separated parts: sb3, cdacn, interop")
    a = p.parse_args()
    out = pathlib.Path(a.out)
    if out.exists() and any(out.iterdir()):
        sys.exit(f"compare.py: {out} is not empty; give a new folder")
    if not os.access(a.cdacn, os.X_OK):
        sys.exit(f"compare.py: no cdacn binary at {a.cdacn}")
    out.mkdir(parents=True, exist_ok=True)
    parts = set(a.only.split(","))
    jobs = []
    with futures.ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for seed in range(a.seeds):
            for kind in ("td3", "ddpg"):
                if "sb3" in parts:
                    jobs.append(pool.submit(sb3_run, kind, seed, a.steps, "Pendulum-v1"))
                if "cdacn" in parts:
                    jobs.append(pool.submit(cdacn_run, a.cdacn, kind, seed, a.steps, out))
            if "interop" in parts:
                jobs.append(pool.submit(sb3_run, "td3", seed, a.steps, "cdacn/Pendulum-v1"))
        rows = []
        with open(out / "runs.jsonl", "w") as log:
            for job in futures.as_completed(jobs):
                row = job.result()
                rows.append(row)
                log.write(json.dumps(row) + "\n")
                log.flush()
                print(json.dumps(row), flush=True)
    text = table(rows)
    (out / "table.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
