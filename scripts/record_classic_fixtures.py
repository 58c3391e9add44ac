"""Records CartPole-v1 and Acrobot-v1 trajectories from gymnasium 1.4.0 for the bit-exact replay
tests (tests/control_classic.rs). Run from the repository root:

    python3 -m venv /tmp/venv-gym && /tmp/venv-gym/bin/pip install gymnasium==1.4.0
    /tmp/venv-gym/bin/python scripts/record_classic_fixtures.py

Format, one record per line, floats written with repr() (shortest round-trip, exact as f64):
    episode NAME
    init S0 S1 ... | O0 O1 ...          the state after reset (env.unwrapped.state), observation
    step A S0 S1 ... | O0 O1 ... | REWARD TERMINATED TRUNCATED
where S is the full internal state after the step and O the float32 observation.
"""

import gymnasium as gym
import numpy as np

assert gym.__version__ == "1.4.0", gym.__version__


def fmt(values):
    return " ".join(repr(float(v)) for v in values)


def record(out, env_id, name, seed, policy, action_seed):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    state = np.array(env.unwrapped.state, dtype=np.float64)
    out.write(f"episode {name} env={env_id} reset_seed={seed}\n")
    out.write(f"init {fmt(state)} | {fmt(obs)}\n")
    while True:
        action = policy(np.array(env.unwrapped.state, dtype=np.float64), rng)
        obs, reward, terminated, truncated, _ = env.step(action)
        state = np.array(env.unwrapped.state, dtype=np.float64)
        out.write(
            f"step {action} {fmt(state)} | {fmt(obs)} | {float(reward)!r} "
            f"{int(terminated)} {int(truncated)}\n"
        )
        if terminated or truncated:
            break


def uniform(n):
    return lambda s, rng: int(rng.integers(n))


def cartpole_balance(s, rng):
    # A linear controller that keeps the pole up for the whole 500-step episode.
    x, x_dot, theta, theta_dot = s
    return int(theta + 0.5 * theta_dot + 0.01 * x + 0.05 * x_dot > 0.0)


def acrobot_pump(s, rng):
    # Energy pumping: torque along the summed joint velocities swings the tip up (268 steps).
    return 2 if s[2] + s[3] > 0.0 else 0


def main():
    path_cp = "tests/fixtures/cartpole_v1.txt"
    path_ac = "tests/fixtures/acrobot_v1.txt"
    with open(path_cp, "w") as f:
        f.write("# CartPole-v1 trajectories from gymnasium 1.4.0 (scripts/record_classic_fixtures.py)\n")
        record(f, "CartPole-v1", "seed42_action0", 42, lambda s, rng: 0, 0)
        for k in range(3):
            record(f, "CartPole-v1", f"random{k}", 100 + k, uniform(2), k)
        record(f, "CartPole-v1", "balance", 7, cartpole_balance, 0)
    with open(path_ac, "w") as f:
        f.write("# Acrobot-v1 trajectories from gymnasium 1.4.0 (scripts/record_classic_fixtures.py)\n")
        record(f, "Acrobot-v1", "pump", 3, acrobot_pump, 0)
        record(f, "Acrobot-v1", "random0", 11, uniform(3), 5)


if __name__ == "__main__":
    main()
