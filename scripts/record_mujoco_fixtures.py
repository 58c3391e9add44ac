"""Records Hopper-v4 and Walker2d-v4 references from gymnasium[mujoco] 1.4.0 for the rapier2d
comparison tests (tests/control_walkers.rs). Run from the repository root:

    python3 -m venv /tmp/venv-gym && /tmp/venv-gym/bin/pip install "gymnasium[mujoco]==1.4.0"
    /tmp/venv-gym/bin/python scripts/record_mujoco_fixtures.py

Writes tests/fixtures/{hopper,walker2d}_v4.txt:
    body NAME MASS IYY                  mass and inertia about the hinge axis (MuJoCo's compiler)
    step K A0 A1 ... | QPOS ... | QVEL ... | REWARD TERMINATED
for 60 steps from the noise-free reset state (init_qpos, init_qvel) under uniform actions from
numpy.random.default_rng(0), continuing after termination so the whole window is compared;
and the mean episode length of a uniform random policy (1000 episodes, seeds 0..999), and the
env steps per second of that random-policy loop, as comment lines.
"""

import time

import gymnasium as gym
import mujoco
import numpy as np

assert gym.__version__ == "1.4.0", gym.__version__


def fmt(values):
    return " ".join(repr(float(v)) for v in values)


def record(env_id, path, steps=60, episodes=1000):
    env = gym.make(env_id)
    u = env.unwrapped
    m = u.model
    lines = [f"# {env_id} from gymnasium {gym.__version__}, mujoco {mujoco.__version__}"]
    for b in range(1, m.nbody):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
        # body_inertia is diagonal in the principal frame; the hinge axis y is its second axis
        # for every body here (the foot's principal frame is rotated about y).
        lines.append(f"body {name} {float(m.body_mass[b])!r} {float(m.body_inertia[b][1])!r}")
    env.reset(seed=0)
    u.set_state(u.init_qpos.copy(), u.init_qvel.copy())
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    lines.append(f"init {fmt(u.data.qpos)} | {fmt(u.data.qvel)}")
    for k in range(steps):
        a = rng.uniform(low, high)
        # u.step skips the TimeLimit / order-enforcing wrappers and allows stepping past
        # termination, so the whole 60-step window is compared.
        _, reward, terminated, _, _ = u.step(a)
        lines.append(
            f"step {k + 1} {fmt(a)} | {fmt(u.data.qpos)} | {fmt(u.data.qvel)} | "
            f"{float(reward)!r} {int(terminated)}"
        )
    lengths = []
    total_steps = 0
    start = time.perf_counter()
    for ep in range(episodes):
        env.reset(seed=ep)
        env.action_space.seed(ep)
        n = 0
        while True:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            n += 1
            if terminated or truncated:
                break
        lengths.append(n)
        total_steps += n
    elapsed = time.perf_counter() - start
    lines.append(
        f"# random policy: {episodes} episodes, mean length {np.mean(lengths):.3f} "
        f"(std {np.std(lengths):.3f}), {total_steps / elapsed:.0f} env steps/s with resets"
    )
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    print(lines[-1])


record("Hopper-v4", "tests/fixtures/hopper_v4.txt")
record("Walker2d-v4", "tests/fixtures/walker2d_v4.txt")
