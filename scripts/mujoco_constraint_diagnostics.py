"""Per-timestep constraint activity of gymnasium[mujoco] 1.4.0 Walker2d-v4 along the fixture
trajectory of tests/fixtures/walker2d_v4.txt (noise-free reset state, uniform actions from
numpy.random.default_rng(0)), for diagnosing the rapier model (src/control/planar.rs):

    /tmp/venv-gym/bin/python scripts/mujoco_constraint_diagnostics.py [OUT.txt]

Writes one line per 0.002 s MuJoCo timestep: qpos, the active joint limits (signed distance,
negative = violated, and force) and the floor contacts (geom, x, distance, normal and tangential
force). Then prints how far MuJoCo's own trajectory moves over 10/20/30/60 steps when the
integrator is switched from RK4 to Euler, or the joint limits are disabled.

What it showed: MuJoCo's soft limits are violated by up to 0.24 rad (thigh) and 0.18 rad (feet)
and the feet sink up to 3 cm into the floor, with zero force while the violation is receding:
rapier's near-rigid limits and contacts cannot follow that.
"""

import sys

import gymnasium as gym
import mujoco
import numpy as np

assert gym.__version__ == "1.4.0", gym.__version__


def run(variant="base", steps=60, out=None):
    env = gym.make("Walker2d-v4")
    u = env.unwrapped
    m, d = u.model, u.data
    if variant == "nolimits":
        m.jnt_limited[:] = 0
    if variant == "euler":
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    env.reset(seed=0)
    u.set_state(u.init_qpos.copy(), u.init_qvel.copy())
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    qpos, lines = [], []
    name = lambda kind, i: mujoco.mj_id2name(m, kind, i)
    for k in range(steps):
        d.ctrl[:] = rng.uniform(low, high)
        for s in range(u.frame_skip):
            mujoco.mj_step(m, d)
            if out is None:
                continue
            lim = [
                f"{name(mujoco.mjtObj.mjOBJ_JOINT, d.efc_id[i])}:dist={d.efc_pos[i]:.4f},f={d.efc_force[i]:.2f}"
                for i in range(d.nefc)
                if d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT
            ]
            con = []
            for c in range(d.ncon):
                ct = d.contact[c]
                f6 = np.zeros(6)
                mujoco.mj_contactForce(m, d, c, f6)
                g = name(mujoco.mjtObj.mjOBJ_GEOM, ct.geom2 if ct.geom1 == 0 else ct.geom1)
                con.append(f"{g}:x={ct.pos[0]:.3f},dist={ct.dist:.5f},fn={f6[0]:.1f},ft={f6[1]:.1f}")
            lines.append(
                f"{k + 1}.{s} q={np.round(d.qpos, 4).tolist()} "
                f"limits=[{' '.join(lim)}] contacts=[{' '.join(con)}]"
            )
        qpos.append(d.qpos.copy())
    if out is not None:
        with open(out, "w") as f:
            f.write("\n".join(lines) + "\n")
    return np.array(qpos)


if __name__ == "__main__":
    base = run(out=sys.argv[1] if len(sys.argv) > 1 else "/tmp/walker_constraints.txt")
    for variant in ["euler", "nolimits"]:
        q = run(variant)
        for n in [10, 20, 30, 60]:
            e = np.abs(q[:n] - base[:n])
            print(f"{variant} vs RK4, {n} steps: torso {e[:, :3].max():.4f} joints {e[:, 3:].max():.4f}")
