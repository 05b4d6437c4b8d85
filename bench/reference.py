#!/usr/bin/python3
"""PyTorch (Python) reference of one C-DACN learner iteration, for `cdacn bench`.

The same maths as src/agent/learner.cpp, written the way a Python user would write it
(CleanRL style, nothing tuned): the networks of src/nn/networks.cpp, one iteration =
act once at batch 1, sample 32 transitions from a filled replay memory, the critic target
from the target networks (Eq. 1), one torso pass for both heads when consolidated, the
actor direction of the chosen rule (Algorithm 2 step 6), one backward of both losses, both Adam
steps, and a hard target copy every C iterations. The replay memory here keeps stacked
observations in a numpy array (obs[i + 1] is the next observation of transition i); the
sampling cost is the same kind (a gather of 2 x 32 stacks).

Runs with Debian's python3-torch (1.13): /usr/bin/python3 bench/reference.py --help.
Prints one JSON object: {"iterations_per_second": [...one per repeat...], ...}.
"""
import argparse
import json
import sys
import time

try:
    import numpy as np
    import torch
    import torch.nn as nn
except ImportError as e:  # cdacn bench reports the reference as unavailable
    print(json.dumps({"error": f"cannot import {e.name}"}))
    sys.exit(3)


def torso(pixels, obs_dim, frames, features, slope):
    if pixels:  # Figure 5: 84 -> 20 -> 9 -> 7
        return nn.Sequential(
            nn.Conv2d(frames, 64, 8, stride=4), nn.LeakyReLU(slope),
            nn.Conv2d(64, 64, 4, stride=2), nn.LeakyReLU(slope),
            nn.Conv2d(64, 64, 3, stride=1), nn.LeakyReLU(slope),
            nn.Flatten(), nn.Linear(64 * 7 * 7, features), nn.LeakyReLU(slope))
    return nn.Sequential(nn.Linear(obs_dim, features), nn.LeakyReLU(slope))


class ActorCritic(nn.Module):
    def __init__(self, a):
        super().__init__()
        self.pixels, self.consolidated, self.slope = a.observation == "pixels", a.arch == "consolidated", 0.01
        make = lambda: torso(self.pixels, a.obs_dim, 4, 256, self.slope)
        self.torso = make()
        self.critic_torso = None if self.consolidated else make()
        self.actor = nn.Sequential(nn.Linear(256, 128), nn.LeakyReLU(self.slope),
                                   nn.Linear(128, a.action_dim), nn.Tanh())
        self.critic = nn.Sequential(nn.Linear(256 + a.action_dim, 128), nn.LeakyReLU(self.slope),
                                    nn.Linear(128, 1))

    def features(self, obs):
        x = obs.float().div(255.0) if self.pixels else obs
        f = self.torso(x)
        return (f, f) if self.consolidated else (f, self.critic_torso(x))

    def q(self, f, a):
        return self.critic(torch.cat([f, a], 1))

    def actor_parameters(self, two_adam=False):
        # With two Adam updates the shared torso is in the actor's optimiser too.
        shares = not self.consolidated or two_adam
        return list(self.actor.parameters()) + (list(self.torso.parameters()) if shares else [])

    def critic_parameters(self):
        torso = self.torso if self.consolidated else self.critic_torso
        return list(self.critic.parameters()) + list(torso.parameters())


def delta_a(rule, a, pi, q_a, q_pi, dq_da, delta_c, min_step=1e-2, min_norm=1e-6):
    """Algorithm 2 step 6, as src/agent/actor_rules.cpp."""
    def sample():
        d = a - pi
        run = torch.sign(d) * d.abs().clamp_min(min_step)
        rise = (q_a - q_pi) * (q_a > q_pi)
        return torch.where(d == 0, torch.zeros_like(d), rise / run)
    if rule == "G":
        return dq_da
    if rule == "S":
        return sample()
    if rule == "H":
        return torch.where(q_a > q_pi, sample(), dq_da)
    d = a - pi  # TD
    norm = d.norm(dim=1, keepdim=True)
    gain = torch.where((delta_c > 0) & (norm > min_norm), delta_c / norm.clamp_min(min_norm),
                       torch.zeros_like(delta_c))
    return gain * d


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--observation", choices=["pixels", "state"], default="pixels")
    p.add_argument("--arch", choices=["consolidated", "separate"], default="consolidated")
    p.add_argument("--rule", choices=["S", "TD", "G", "H"], default="G")
    p.add_argument("--obs-dim", type=int, default=4)
    p.add_argument("--action-dim", type=int, default=1)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--iterations", type=int, default=100)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--memory", type=int, default=5000, help="transitions in the filled memory")
    p.add_argument("--target-period", type=int, default=512)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--torso-update", choices=["two-adam", "summed"], default="two-adam",
                   help="shared torso: an actor and a critic Adam step, or one Adam on the sum")
    a = p.parse_args()
    if a.threads < 1 or a.iterations < 1 or a.repeats < 1 or a.memory < 2:
        p.error("--threads, --iterations, --repeats must be >= 1 and --memory >= 2")
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    gamma, lr, batch = 0.95, 2.5e-5, 32

    if a.observation == "pixels":
        memory = rng.integers(0, 256, size=(a.memory + 1, 4, 84, 84), dtype=np.uint8)
    else:
        memory = rng.standard_normal((a.memory + 1, a.obs_dim)).astype(np.float32)
    actions = rng.uniform(-1, 1, (a.memory, a.action_dim)).astype(np.float32)
    rewards = rng.standard_normal((a.memory, 1)).astype(np.float32)
    terminated = np.zeros((a.memory, 1), dtype=np.float32)

    online = ActorCritic(a)
    target = ActorCritic(a)
    target.load_state_dict(online.state_dict())
    for q in target.parameters():
        q.requires_grad_(False)
    two_adam = a.arch == "consolidated" and a.torso_update == "two-adam"
    actor_opt = torch.optim.Adam(online.actor_parameters(two_adam), lr=lr)
    critic_opt = torch.optim.Adam(online.critic_parameters(), lr=lr)

    def iteration(t):
        with torch.inference_mode():  # step 1: the policy's action at batch 1
            f, _ = online.features(torch.from_numpy(memory[t % a.memory][None]))
            online.actor(f).numpy()
        i = rng.integers(0, a.memory, size=batch)  # step 3: sample
        s, s2 = torch.from_numpy(memory[i]), torch.from_numpy(memory[i + 1])
        act, r = torch.from_numpy(actions[i]), torch.from_numpy(rewards[i])
        term = torch.from_numpy(terminated[i])
        with torch.no_grad():  # Eq. (1)
            fa2, fc2 = target.features(s2)
            y = r + gamma * (1 - term) * target.q(fc2, target.actor(fa2))
        fa, fc = online.features(s)  # one torso pass when consolidated
        q_a = online.q(fc, act)
        dc = y - q_a
        critic_loss = 0.5 * dc.pow(2).mean()
        pi = online.actor(fa)
        pi_d = pi.detach()
        dq_da = q_pi = None
        if a.rule in ("G", "H"):
            pi_in = pi_d.clone().requires_grad_(True)
            q_pi = online.q(fc.detach(), pi_in)
            dq_da = torch.autograd.grad(q_pi.sum(), pi_in)[0]
            q_pi = q_pi.detach()
        else:
            with torch.no_grad():
                q_pi = online.q(fc.detach(), pi_d)
        da = delta_a(a.rule, act, pi_d, q_a.detach(), q_pi, dq_da, dc.detach())
        actor_loss = 0.5 * (pi - (pi_d + da)).pow(2).sum(1).mean()
        actor_opt.zero_grad()
        critic_opt.zero_grad()
        if two_adam:  # steps 6 and 7 as two updates, both gradients at the same parameters
            kappa = [q for g in actor_opt.param_groups for q in g["params"]]
            theta = [q for g in critic_opt.param_groups for q in g["params"]]
            g_actor = torch.autograd.grad(actor_loss, kappa, retain_graph=True, allow_unused=True)
            g_critic = torch.autograd.grad(critic_loss, theta, allow_unused=True)
            for q, g in zip(kappa, g_actor):
                q.grad = g
            actor_opt.step()
            for q, g in zip(theta, g_critic):
                q.grad = g
            critic_opt.step()
        else:
            (critic_loss + actor_loss).backward()
            actor_opt.step()
            critic_opt.step()
        stats = (critic_loss.item(), q_a.detach().mean().item(), actor_loss.item(),
                 (da != 0).any(1).float().mean().item())
        if (t + 1) % a.target_period == 0:  # step 8
            target.load_state_dict(online.state_dict())
        return stats

    for t in range(5):  # warm-up (first-call allocations, oneDNN primitive creation)
        iteration(t)
    rates = []
    for _ in range(a.repeats):
        start = time.perf_counter()
        for t in range(a.iterations):
            iteration(t)
        rates.append(a.iterations / (time.perf_counter() - start))
    print(json.dumps({"implementation": "pytorch-python", "torch": torch.__version__,
                      "python": sys.version.split()[0], "threads": a.threads,
                      "observation": a.observation, "arch": a.arch, "rule": a.rule,
                      "torso_update": a.torso_update,
                      "iterations": a.iterations, "iterations_per_second": rates}))


if __name__ == "__main__":
    main()
