//! Hopper and Walker on rapier2d against gymnasium[mujoco] 1.4.0 Hopper-v4 / Walker2d-v4,
//! fixtures from scripts/record_mujoco_fixtures.py: the model's masses and inertias, a 60-step
//! trajectory from the noise-free reset state under seeded uniform actions, and the mean episode
//! length of a uniform random policy.

use aggrevated::control::{rng_from_seed, Action, Env, Hopper, Walker};
use rand::RngExt;

/// (action, qpos, qvel, reward, terminated) after one step.
type Record = (Vec<f64>, Vec<f64>, Vec<f64>, f64, bool);

struct Fixture {
    bodies: Vec<(String, f64, f64)>,
    init: (Vec<f64>, Vec<f64>),
    steps: Vec<Record>,
    mean_random_length: f64,
}

fn floats(s: &str) -> Vec<f64> {
    s.split_whitespace().map(|t| t.parse().unwrap()).collect()
}

fn load(path: &str) -> Fixture {
    let text = std::fs::read_to_string(path).unwrap();
    let mut f = Fixture {
        bodies: vec![],
        init: (vec![], vec![]),
        steps: vec![],
        mean_random_length: f64::NAN,
    };
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# random policy: ") {
            let after = rest.split("mean length ").nth(1).unwrap();
            f.mean_random_length = after.split_whitespace().next().unwrap().parse().unwrap();
        } else if let Some(rest) = line.strip_prefix("body ") {
            let t: Vec<&str> = rest.split_whitespace().collect();
            f.bodies.push((
                t[0].to_string(),
                t[1].parse().unwrap(),
                t[2].parse().unwrap(),
            ));
        } else if let Some(rest) = line.strip_prefix("init ") {
            let p: Vec<&str> = rest.split('|').collect();
            f.init = (floats(p[0]), floats(p[1]));
        } else if let Some(rest) = line.strip_prefix("step ") {
            let p: Vec<&str> = rest.split('|').collect();
            let head = floats(p[0]);
            let tail = floats(p[3]);
            f.steps.push((
                head[1..].to_vec(),
                floats(p[1]),
                floats(p[2]),
                tail[0],
                tail[1] != 0.0,
            ));
        }
    }
    assert_eq!(f.steps.len(), 60, "{path}");
    f
}

/// Largest absolute deviations from MuJoCo over a window of steps.
#[derive(Debug, Default)]
struct Errors {
    /// Torso x, z and angle (qpos[0..3]).
    torso: f64,
    /// Hinge angles (qpos[3..]).
    joints: f64,
    qvel: f64,
    /// Per-step reward, over the steps before MuJoCo terminates.
    reward: f64,
    /// First step at which each side reports termination.
    terminated_at: (Option<usize>, Option<usize>),
}

trait Robot: Env {
    fn set(&mut self, qpos: &[f64], qvel: &[f64]);
    fn sim(&mut self, a: &[f64]);
    fn q(&self) -> Vec<f64>;
    fn v(&self) -> Vec<f64>;
}

macro_rules! robot {
    ($t:ty) => {
        impl Robot for $t {
            fn set(&mut self, qpos: &[f64], qvel: &[f64]) {
                self.set_qpos_qvel(qpos, qvel).unwrap()
            }
            fn sim(&mut self, a: &[f64]) {
                self.simulate(a).unwrap()
            }
            fn q(&self) -> Vec<f64> {
                self.qpos()
            }
            fn v(&self) -> Vec<f64> {
                self.qvel()
            }
        }
    };
}
robot!(Hopper);
robot!(Walker);

fn max_abs(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Replays the fixture's actions for `steps` steps; past termination the physics goes on
/// through `simulate`, as MuJoCo's did when the fixture was recorded.
fn compare<E: Robot>(env: &mut E, fx: &Fixture, steps: usize) -> Errors {
    env.set(&fx.init.0, &fx.init.1);
    let mut e = Errors::default();
    let mut live = true;
    for (k, (a, q, v, r, term)) in fx.steps.iter().take(steps).enumerate() {
        if live {
            let s = env.step(Action::Continuous(a)).unwrap();
            if e.terminated_at.1.is_none() && e.terminated_at.0.is_none() {
                e.reward = e.reward.max((-s.cost - r).abs());
            }
            if s.terminated {
                e.terminated_at.0 = Some(k + 1);
                live = false;
            }
        } else {
            env.sim(a);
        }
        if *term && e.terminated_at.1.is_none() {
            e.terminated_at.1 = Some(k + 1);
        }
        let (eq, ev) = (env.q(), env.v());
        e.torso = e.torso.max(max_abs(&eq[..3], &q[..3]));
        e.joints = e.joints.max(max_abs(&eq[3..], &q[3..]));
        e.qvel = e.qvel.max(max_abs(&ev, v));
    }
    e
}

fn mean_random_episode_length<E: Env>(env: &mut E, episodes: u64) -> f64 {
    let dim = env.action_space().dim();
    let mut total = 0usize;
    let mut a = vec![0.0; dim];
    for ep in 0..episodes {
        env.reset(ep);
        let mut rng = rng_from_seed(1_000_000 + ep);
        loop {
            a.iter_mut().for_each(|x| *x = rng.random_range(-1.0..1.0));
            let s = env.step(Action::Continuous(&a)).unwrap();
            total += 1;
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    total as f64 / episodes as f64
}

fn check_bodies(fx: &Fixture, ours: Vec<(&'static str, f64, f64)>) {
    assert_eq!(fx.bodies.len(), ours.len());
    for ((name, m, i), (our_name, our_m, our_i)) in fx.bodies.iter().zip(ours) {
        assert_eq!(name, our_name);
        assert!((m - our_m).abs() <= 1e-9 * m, "{name} mass {our_m} vs {m}");
        assert!(
            (i - our_i).abs() <= 1e-6 * i,
            "{name} inertia {our_i} vs {i}"
        );
    }
}

#[test]
fn masses_and_inertias_match_mujoco() {
    check_bodies(
        &load("tests/fixtures/hopper_v4.txt"),
        Hopper::new().body_inertias(),
    );
    check_bodies(
        &load("tests/fixtures/walker2d_v4.txt"),
        Walker::new().body_inertias(),
    );
}

/// Stated tolerances (max abs error against MuJoCo): the 26 steps before MuJoCo's Hopper
/// terminates: torso 0.03, joints 0.03 rad, per-step reward 0.2; all 60 steps: torso and joints
/// 0.05 (measured: 0.0053 / 0.0051 and 0.017 / 0.018). The termination step must agree within
/// one step.
#[test]
fn hopper_follows_mujoco_trajectory() {
    let fx = load("tests/fixtures/hopper_v4.txt");
    let mut env = Hopper::new();
    let e26 = compare(&mut env, &fx, 26);
    let e60 = compare(&mut env, &fx, 60);
    println!("Hopper vs MuJoCo, 26 steps: {e26:?}\nHopper vs MuJoCo, 60 steps: {e60:?}");
    assert!(e26.torso < 0.03 && e26.joints < 0.03, "{e26:?}");
    assert!(e26.reward < 0.2, "{e26:?}");
    assert!(e60.torso < 0.05 && e60.joints < 0.05, "{e60:?}");
    let (ours, theirs) = e60.terminated_at;
    let (ours, theirs) = (ours.expect("Hopper terminates"), theirs.unwrap());
    assert!(
        ours.abs_diff(theirs) <= 1,
        "terminated at {ours}, MuJoCo at {theirs}"
    );
}

/// Stated tolerances (max abs error against MuJoCo; torso x, z in m and angle in rad, joints in
/// rad): the first 50 steps: torso 0.05, joints 0.1, per-step reward 0.25; all 60 steps: torso
/// 0.15, joints 0.3. Measured: 10 / 20 / 30 / 50 / 60 steps torso 0.0025 / 0.013 / 0.030 /
/// 0.035 / 0.099, joints 0.024 / 0.037 / 0.046 / 0.068 / 0.19 (the rapier limits and contacts
/// before MuJoCo's soft constraints were reproduced: 0.034 / 0.10 / 0.13 / - / 0.81 and
/// 0.11 / 0.54 / 0.54 / - / 0.79, falling at step 26). Past step 52 the right foot joint
/// (up to 0.19 rad at step 54) and then the torso angle (0.10 at step 60) drift: MuJoCo's
/// Walker is that sensitive there on its own: switching only its integrator from RK4 to Euler
/// moves its trajectory by torso 0.013 / 0.11 and joints 0.14 / 0.29 over 30 / 60 steps, and our
/// constraint forces are evaluated once per 0.002 s timestep where RK4 evaluates them four times.
#[test]
fn walker_follows_mujoco_trajectory() {
    let fx = load("tests/fixtures/walker2d_v4.txt");
    let mut env = Walker::new();
    for n in [10, 20, 30] {
        println!(
            "Walker vs MuJoCo, {n} steps: {:?}",
            compare(&mut env, &fx, n)
        );
    }
    let e50 = compare(&mut env, &fx, 50);
    let e60 = compare(&mut env, &fx, 60);
    println!("Walker vs MuJoCo, 50 steps: {e50:?}\nWalker vs MuJoCo, 60 steps: {e60:?}");
    assert!(e50.torso < 0.05 && e50.joints < 0.1, "{e50:?}");
    assert!(e50.reward < 0.25, "{e50:?}");
    assert!(e60.torso < 0.15 && e60.joints < 0.3, "{e60:?}");
    assert_eq!(
        e60.terminated_at,
        (None, None),
        "neither falls within 60 steps"
    );
}

/// MuJoCo (1000 episodes): Hopper 22.51, Walker 21.38 steps. The standard error of a 1000-episode
/// mean is about 0.4 (Hopper) and 0.3 (Walker); the stated tolerance is 1.5 steps.
#[test]
fn random_policy_episode_lengths_match_mujoco() {
    let fh = load("tests/fixtures/hopper_v4.txt");
    let fw = load("tests/fixtures/walker2d_v4.txt");
    let lh = mean_random_episode_length(&mut Hopper::new(), 1000);
    let lw = mean_random_episode_length(&mut Walker::new(), 1000);
    println!(
        "random-policy mean episode length: Hopper {lh:.2} (MuJoCo {:.2}), Walker {lw:.2} (MuJoCo {:.2})",
        fh.mean_random_length, fw.mean_random_length
    );
    assert!((lh - fh.mean_random_length).abs() < 1.5, "Hopper {lh}");
    assert!((lw - fw.mean_random_length).abs() < 1.5, "Walker {lw}");
}
