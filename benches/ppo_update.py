"""PyTorch twin of `understudy bench update`: the same PPO minibatch step, the same sizes.

Actor MLP 300 -> [512, 256, 128] ELU -> 29 with a learned log-std, critic 450 -> [512, 256, 128]
ELU -> 1; clipped surrogate, clipped value loss, entropy bonus, KL (no grad), gradient-norm
clipping, Adam. Medians of 12 repetitions after 2 warm-ups, as understudy reports them.

    python benches/ppo_update.py --threads 2

Only for comparing against the anchor a Python user has; understudy never runs Python.
"""

import argparse
import math
import statistics
import time

import torch
from torch import nn


def mlp(inputs, hidden, outputs):
    layers, width = [], inputs
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ELU()]
        width = h
    layers.append(nn.Linear(width, outputs))
    return nn.Sequential(*layers)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--actor-obs", type=int, default=300)
    p.add_argument("--critic-obs", type=int, default=450)
    p.add_argument("--actions", type=int, default=29)
    p.add_argument("--batch", type=int, default=24576)
    p.add_argument("--infer-rows", type=int, default=4096)
    p.add_argument("--reps", type=int, default=12)
    p.add_argument("--threads", type=int, default=2)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(5)

    actor = mlp(a.actor_obs, [512, 256, 128], a.actions)
    critic = mlp(a.critic_obs, [512, 256, 128], 1)
    log_std = nn.Parameter(torch.zeros(a.actions))
    params = list(actor.parameters()) + list(critic.parameters()) + [log_std]
    opt = torch.optim.Adam(params, lr=1e-3)

    obs = torch.rand(a.batch, a.actor_obs) * 2 - 1
    cobs = torch.rand(a.batch, a.critic_obs) * 2 - 1
    with torch.no_grad():
        old_mean = actor(obs)
        old_std = log_std.exp().expand_as(old_mean)
        actions = old_mean + old_std * (torch.rand_like(old_mean) * 3 - 1.5)
        dist = torch.distributions.Normal(old_mean, old_std)
        old_log_prob = dist.log_prob(actions).sum(-1)
        old_values = critic(cobs).squeeze(-1)
    advantages = torch.rand(a.batch) * 2 - 1
    returns = torch.rand(a.batch) * 4 - 2
    clip, value_coef, entropy_coef = 0.2, 1.0, 0.005

    forward, backward, optimizer, infer = [], [], [], []
    for rep in range(a.reps + 2):
        t0 = time.perf_counter()
        mean = actor(obs)
        ls = log_std.expand_as(mean)
        std = ls.exp()
        log_prob = (-0.5 * ((actions - mean) / std) ** 2 - ls - 0.5 * math.log(2 * math.pi)).sum(-1)
        entropy = (ls + 0.5 + 0.5 * math.log(2 * math.pi)).sum(-1).mean()
        with torch.no_grad():
            kl = (torch.log(std / old_std) + (old_std**2 + (old_mean - mean) ** 2) / (2 * std**2) - 0.5).sum(-1).mean()
        ratio = torch.exp(log_prob - old_log_prob)
        surrogate = torch.max(-advantages * ratio, -advantages * ratio.clamp(1 - clip, 1 + clip)).mean()
        value = critic(cobs).squeeze(-1)
        clipped = old_values + (value - old_values).clamp(-clip, clip)
        value_loss = torch.max((value - returns) ** 2, (clipped - returns) ** 2).mean()
        loss = surrogate + value_coef * value_loss - entropy_coef * entropy
        t1 = time.perf_counter()
        opt.zero_grad()
        loss.backward()
        t2 = time.perf_counter()
        nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        t3 = time.perf_counter()
        with torch.no_grad():
            actor(obs[: a.infer_rows])
        t4 = time.perf_counter()
        if rep >= 2:
            forward.append(t1 - t0)
            backward.append(t2 - t1)
            optimizer.append(t3 - t2)
            infer.append(t4 - t3)
        float(kl)

    med = lambda xs: statistics.median(xs) * 1e3
    total = [f + b + o for f, b, o in zip(forward, backward, optimizer)]
    print(f"PyTorch {torch.__version__}, {a.threads} threads")
    print(f"  train step, {a.batch} rows  {med(total):8.1f} ms  (forward {med(forward):.1f}, "
          f"backward {med(backward):.1f}, optimizer {med(optimizer):.1f})")
    print(f"  actor inference, {a.infer_rows} rows {med(infer):6.1f} ms")
    print(f"  one PPO update (5 x 4 steps) {med(total) * 20 / 1e3:5.1f} s")


if __name__ == "__main__":
    main()
