"""Steps per second of the gymnasium 1.4.0 references under the protocol of
`aggrevated bench envs`: uniformly random actions, resets included, median of repeats.

    /tmp/venv-gym/bin/python scripts/bench_gymnasium.py [--steps 20000] [--repeats 3]

Prints one JSON object keyed like `aggrevated bench envs --json`.
"""

import argparse
import json
import time
import warnings

import gymnasium as gym
import numpy as np

warnings.filterwarnings("ignore")
IDS = {
    "CartPole-v1": "CartPole-v1",
    "Acrobot-v1": "Acrobot-v1",
    "Hopper": "Hopper-v4",
    "Walker": "Walker2d-v4",
}


def rate(env_id, steps, seed):
    env = gym.make(env_id)
    env.action_space.seed(seed)
    done, episode = 0, 0
    start = time.perf_counter()
    while done < steps:
        env.reset(seed=seed + episode)
        episode += 1
        while True:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            done += 1
            if terminated or truncated:
                break
    return done / (time.perf_counter() - start)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    out = {}
    for name, env_id in IDS.items():
        rates = sorted(rate(env_id, args.steps, r) for r in range(args.repeats))
        out[name] = rates[len(rates) // 2]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
