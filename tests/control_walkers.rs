//! Hopper and Walker on rapier2d against gymnasium[mujoco] 1.4.0 Hopper-v4 / Walker2d-v4
//! (fixtures from scripts/record_mujoco_fixtures.py).

use aggrevated::control::{Action, Env, Hopper, Walker};

struct Fixture {
    bodies: Vec<(String, f64, f64)>,
    init: (Vec<f64>, Vec<f64>),
    steps: Vec<(Vec<f64>, Vec<f64>, Vec<f64>, f64, bool)>,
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
        mean_random_length: 0.0,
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
    f
}

/// Max abs errors over the window: (qpos, qvel, reward) and the first step at which qpos error
/// exceeded 0.05.
fn compare<E: Env>(
    env: &mut E,
    set: impl Fn(&mut E, &[f64], &[f64]),
    sim: impl Fn(&mut E, &[f64]),
    qpos: impl Fn(&E) -> Vec<f64>,
    qvel: impl Fn(&E) -> Vec<f64>,
    fx: &Fixture,
    steps: usize,
) -> (f64, f64, f64) {
    set(env, &fx.init.0, &fx.init.1);
    let (mut eq, mut ev, mut er) = (0.0f64, 0.0f64, 0.0f64);
    for (k, (a, q, v, r, _term)) in fx.steps.iter().take(steps).enumerate() {
        let s = env.step(Action::Continuous(a));
        if s.is_err() {
            sim(env, a);
        }
        let dq = qpos(env)
            .iter()
            .zip(q)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let dv = qvel(env)
            .iter()
            .zip(v)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        eq = eq.max(dq);
        ev = ev.max(dv);
        if let Ok(s) = s {
            er = er.max((-s.cost - r).abs());
        }
        if std::env::var("AGG_VERBOSE").is_ok() {
            println!(
                "{k:3} dq {dq:.4} dv {dv:.3} z {:.4}/{:.4} rooty {:.4}/{:.4}",
                qpos(env)[1],
                q[1],
                qpos(env)[2],
                q[2]
            );
        }
    }
    (eq, ev, er)
}

#[test]
fn hopper_report() {
    let fx = load("tests/fixtures/hopper_v4.txt");
    let mut env = Hopper::new();
    for n in [10, 20, 26, 60] {
        let e = compare(
            &mut env,
            |e, q, v| e.set_qpos_qvel(q, v).unwrap(),
            |e, a| e.simulate(a).unwrap(),
            |e| e.qpos(),
            |e| e.qvel(),
            &fx,
            n,
        );
        println!("hopper {n}: {e:?}");
    }
}

#[test]
fn walker_report() {
    let fx = load("tests/fixtures/walker2d_v4.txt");
    let mut env = Walker::new();
    for n in [10, 20, 30, 60] {
        let e = compare(
            &mut env,
            |e, q, v| e.set_qpos_qvel(q, v).unwrap(),
            |e, a| e.simulate(a).unwrap(),
            |e| e.qpos(),
            |e| e.qvel(),
            &fx,
            n,
        );
        println!("walker {n}: {e:?}");
    }
}

#[test]
fn walker_dbg() {
    let fx = load("tests/fixtures/walker2d_v4.txt");
    let mut env = Walker::new();
    env.set_qpos_qvel(&fx.init.0, &fx.init.1).unwrap();
    let mut h = Hopper::new();
    let fh = load("tests/fixtures/hopper_v4.txt");
    h.set_qpos_qvel(&fh.init.0, &fh.init.1).unwrap();
    for (a, _, _, _, _) in fh.steps.iter().take(1) {
        h.simulate(a).unwrap();
    }
    println!("momentum {:?}", h.debug_momentum());
    h.set_qpos_qvel(&fh.init.0, &fh.init.1).unwrap();
    h.simulate(&[0.0, 0.0, 0.0]).unwrap();
    println!(
        "zero-action momentum {:?} qvel {:?}",
        h.debug_momentum(),
        h.qvel()
    );
    h.set_qpos_qvel(&fh.init.0, &fh.init.1).unwrap();
    h.simulate(&[0.0, 0.0, 0.0]).unwrap();
    h.simulate(&[0.0, 0.0, 0.0]).unwrap();
    println!(
        "zero-action 2 momentum {:?} qvel {:?}",
        h.debug_momentum(),
        h.qvel()
    );
    println!(
        "hopper qvel after 1: {:?}",
        h.qvel()
            .iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
    );
    for (k, (a, q, v, _r, _)) in fx.steps.iter().take(2).enumerate() {
        env.step(Action::Continuous(a)).unwrap();
        println!(
            "{k} q  {:?}\n  mj {:?}",
            env.qpos()
                .iter()
                .map(|x| format!("{x:.3}"))
                .collect::<Vec<_>>(),
            q.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>()
        );
        println!(
            "  v  {:?}\n  mj {:?}",
            env.qvel()
                .iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>(),
            v.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>()
        );
    }
}

fn random_mean_length<E: Env>(env: &mut E, episodes: u64) -> f64 {
    use rand::{RngExt, SeedableRng};
    let dim = env.action_space().dim();
    let mut total = 0usize;
    for ep in 0..episodes {
        env.reset(ep);
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(1000 + ep);
        let mut a = vec![0.0; dim];
        loop {
            for x in a.iter_mut() {
                *x = rng.random_range(-1.0..1.0);
            }
            let s = env.step(Action::Continuous(&a)).unwrap();
            total += 1;
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    total as f64 / episodes as f64
}

#[test]
fn tune_report() {
    let fh = load("tests/fixtures/hopper_v4.txt");
    let fw = load("tests/fixtures/walker2d_v4.txt");
    let mut h = Hopper::new();
    let mut w = Walker::new();
    let mut out = String::new();
    for n in [5, 10, 26, 60] {
        let e = compare(
            &mut h,
            |e, q, v| e.set_qpos_qvel(q, v).unwrap(),
            |e, a| e.simulate(a).unwrap(),
            |e| e.qpos(),
            |e| e.qvel(),
            &fh,
            n,
        );
        out += &format!("h{n} {:.4} ", e.0);
    }
    for n in [5, 10, 20, 60] {
        let e = compare(
            &mut w,
            |e, q, v| e.set_qpos_qvel(q, v).unwrap(),
            |e, a| e.simulate(a).unwrap(),
            |e| e.qpos(),
            |e| e.qvel(),
            &fw,
            n,
        );
        out += &format!("w{n} {:.4} ", e.0);
    }
    if std::env::var("AGG_LEN").is_ok() {
        let lh = random_mean_length(&mut h, 300);
        let lw = random_mean_length(&mut w, 300);
        out += &format!("len {lh:.2} {lw:.2}");
    }
    println!("TUNE {out}");
}
