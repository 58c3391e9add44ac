//! The mixture learners' defining properties. Conservative policy iteration: its policy is a
//! mixture whose probabilities are the weighted sum of its slots' (slots of weight 0 never
//! evaluated), the harmonic step leaves every classifier at weight 1 / (n + 1), each new
//! classifier is fitted from the previous one, the current policy's Q is its own roll-out cost,
//! and CPI trains on a control task through `train`. Policy boosting: its policy is the softmax
//! of the weighted sum of its slots' logits, each iteration adds one regressor at weight eta,
//! and a regressor fitted long enough reproduces -A* up to a constant per state.

mod learn_common;

use aggrevated::imitation::config::{AdvantageSource, BoostingSettings, CpiSettings};
use aggrevated::imitation::learner::{Ctx, Learner};
use aggrevated::imitation::learners::boosting::Boosting;
use aggrevated::imitation::learners::cpi::Cpi;
use aggrevated::imitation::policy::NnActor;
use aggrevated::imitation::policy_q::policy_cost_to_go;
use aggrevated::imitation::rollout::{argmax_legal, rollout, Record, RollIn};
use aggrevated::imitation::task::prelude::*;
use aggrevated::imitation::{Algo, CheckedConfig, PolicyKind, TrainConfig};
use aggrevated::nn::{
    Architecture, Combine, DistBatch, Episode, EpisodeBatch, HeadConfig, MixtureConfig, Model,
    Policy, RecurrentPolicyConfig,
};
use aggrevated::parsing::{FeatureSet, ParsingTask};
use learn_common::{parsing_task, TREES};
use ndarray::{Array2, Array3};

fn probs(d: &DistBatch<f32>) -> Array3<f32> {
    match d {
        DistBatch::Categorical { probs, .. } => probs.clone(),
        DistBatch::Gaussian { .. } => panic!("not categorical"),
    }
}

type Boxed = Box<dyn Policy<f32>>;

/// A mixture of `slots` copies of `base`, its base policy, and parameters with `weights`, each
/// slot from its own seed.
fn mixture(base: Architecture, weights: &[f32]) -> (Boxed, Boxed, Vec<f32>) {
    mixture_by(Combine::Probabilities, base, weights)
}

fn mixture_by(combine: Combine, base: Architecture, weights: &[f32]) -> (Boxed, Boxed, Vec<f32>) {
    let mc = MixtureConfig {
        base: Box::new(base.clone()),
        slots: weights.len(),
        combine,
    };
    let mix = Architecture::Mixture(mc.clone()).build::<f32>().unwrap();
    let base = base.build::<f32>().unwrap();
    let d = base.num_params();
    let mut params = mix.init_params(1);
    mc.weights_mut(&mut params).copy_from_slice(weights);
    for i in 0..weights.len() {
        mc.slot_mut(&mut params, d, i)
            .copy_from_slice(&base.init_params(10 + i as u64));
    }
    (mix, base, params)
}

fn batch(obs_dim: usize, actions: usize) -> EpisodeBatch<f32> {
    let eps: Vec<Episode<f32>> = [3usize, 2]
        .iter()
        .map(|&n| Episode {
            context: None,
            obs: Array2::from_shape_fn((n, obs_dim), |(t, j)| (t as f32 - j as f32) * 0.3),
            legal: Some(Array2::from_shape_fn((n, actions), |(t, a)| {
                a != t % actions
            })),
        })
        .collect();
    EpisodeBatch::new(&eps).unwrap()
}

#[test]
fn a_mixture_gives_the_weighted_sum_of_its_slots_probabilities() {
    let head = HeadConfig::Categorical { actions: 4 };
    let gru = Architecture::Gru(RecurrentPolicyConfig {
        obs_dim: 3,
        hidden: 5,
        head: head.clone(),
    });
    let mlp = PolicyKind::Mlp { hidden: vec![6] };
    let task = parsing_task(FeatureSet::paper_mlp(), 4, &TREES);
    let mlp = mlp.architecture(&task).unwrap();
    for base in [gru, mlp] {
        let weights = [0.2f32, 0.5, 0.0, 0.3];
        let (mix, single, mut params) = mixture(base, &weights);
        let d = single.num_params();
        let b = batch(single.obs_dim(), 4);
        // A slot of weight 0 is never evaluated: NaN there changes nothing.
        let Architecture::Mixture(mc) = mix.architecture() else {
            panic!("a mixture")
        };
        mc.slot_mut(&mut params, d, 2).fill(f32::NAN);
        let got = probs(&mix.forward(&params, &b).unwrap().dist);
        let mut want = Array3::<f32>::zeros(got.dim());
        for (i, &w) in weights.iter().enumerate().filter(|(_, w)| **w > 0.0) {
            let p = probs(&single.forward(mc.slot(&params, d, i), &b).unwrap().dist);
            want.zip_mut_with(&p, |a, &p| *a += w * p);
        }
        let err = (&got - &want).iter().fold(0f32, |m, v| m.max(v.abs()));
        assert!(err < 1e-6, "forward differs by {err}");
        // Stepping the mixture (each slot's recurrent state side by side) gives the same.
        let mut st = mix.start(&params, 2, None).unwrap();
        for t in 0..2 {
            let obs = b.obs.index_axis(ndarray::Axis(0), t);
            let legal = b.legal.as_ref().unwrap().index_axis(ndarray::Axis(0), t);
            let p = probs(&mix.step(&params, &mut st, obs, Some(legal)).unwrap());
            let step_err = (0..2)
                .flat_map(|e| (0..4).map(move |a| (e, a)))
                .map(|(e, a)| (p[[0, e, a]] - want[[t, e, a]]).abs())
                .fold(0f32, f32::max);
            assert!(step_err < 1e-5, "step {t} differs by {step_err}");
        }
    }
}

#[test]
fn bad_mixtures_are_refused_with_the_reason() {
    let task = parsing_task(FeatureSet::paper_mlp(), 4, &TREES);
    let base = PolicyKind::Mlp { hidden: vec![4] }
        .architecture(&task)
        .unwrap();
    let b = batch(base.build::<f32>().unwrap().obs_dim(), task.num_actions());
    let (mix, _, params) = mixture(base.clone(), &[0.25, 0.25]);
    let e = mix.forward(&params, &b).err().unwrap().to_string();
    assert!(e.contains("sum to 0.5"), "{e}");
    let (mix, _, params) = mixture(base.clone(), &[1.5, -0.5]);
    let e = mix.forward(&params, &b).err().unwrap().to_string();
    assert!(e.contains("weight 1 is -0.5"), "{e}");
    let (mix, _, params) = mixture(base.clone(), &[0.5, 0.5]);
    let trace = mix.forward(&params, &b).unwrap();
    let e = mix
        .backward(&params, &b, &trace, &[])
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("one slot at a time"), "{e}");
    let nested = Architecture::Mixture(MixtureConfig {
        base: Box::new(Architecture::Mixture(MixtureConfig {
            base: Box::new(base),
            slots: 2,
            combine: Combine::Probabilities,
        })),
        slots: 2,
        combine: Combine::Logits,
    });
    let e = nested.build::<f32>().err().unwrap().to_string();
    assert!(e.contains("cannot itself be a mixture"), "{e}");
    let gaussian = Architecture::Mixture(MixtureConfig {
        base: Box::new(Architecture::Gru(RecurrentPolicyConfig {
            obs_dim: 3,
            hidden: 2,
            head: HeadConfig::Gaussian {
                dim: 2,
                init_log_std: 0.0,
            },
        })),
        slots: 2,
        combine: Combine::Probabilities,
    });
    let e = gaussian.build::<f32>().err().unwrap().to_string();
    assert!(e.contains("categorical"), "{e}");
}

/// The four-tree task, a checked CPI config for `iterations`, and its mixture of MLP[8]s.
fn setup(iterations: usize) -> (ParsingTask, CheckedConfig, Box<dyn Policy<f32>>) {
    let task = parsing_task(FeatureSet::paper_mlp(), 4, &TREES);
    let cfg = TrainConfig {
        policy: PolicyKind::Mlp { hidden: vec![8] },
        iterations,
        threads: 1,
        ..TrainConfig::for_algo(Algo::Cpi)
    }
    .check()
    .unwrap();
    let arch = cfg
        .algo
        .trained_architecture(cfg.policy.architecture(&task).unwrap(), iterations);
    (task, cfg, arch.build::<f32>().unwrap())
}

/// `iterations` CPI iterations of `settings`; the mixture's weights after each, and the
/// parameters at the end.
fn run_cpi(settings: CpiSettings, iterations: usize) -> (Vec<Vec<f32>>, Vec<f32>, MixtureConfig) {
    let (task, cfg, policy) = setup(iterations);
    let Architecture::Mixture(mc) = policy.architecture() else {
        panic!("cpi trains a mixture")
    };
    let d = mc.base.build::<f32>().unwrap().num_params();
    let mut params = policy.init_params(1);
    let mut learner = Cpi::new(&settings).unwrap();
    let mut weights = Vec::new();
    for iteration in 1..=iterations {
        let before = params.clone();
        let ctx = Ctx {
            task: &task,
            policy: policy.as_ref(),
            cfg: &cfg,
            iteration,
            seed: 100 + iteration as u64,
        };
        let stats = learner.iterate(&ctx, &mut params).unwrap();
        assert!(stats.skipped.is_none(), "{stats:?}");
        // The new classifier was fitted from the previous one, which stays as it was.
        assert_eq!(
            mc.slot(&params, d, iteration - 1),
            mc.slot(&before, d, iteration - 1)
        );
        assert_ne!(
            mc.slot(&params, d, iteration),
            mc.slot(&params, d, iteration - 1),
            "iteration {iteration} fitted its classifier"
        );
        assert!(mc.slot(&before, d, iteration).iter().all(|&v| v == 0.0));
        weights.push(mc.weights(&params).to_vec());
    }
    (weights, params, mc)
}

#[test]
fn the_harmonic_step_weighs_every_classifier_equally() {
    let settings = CpiSettings {
        episodes: 4,
        steps: 2,
        advantage: AdvantageSource::Expert,
        ..CpiSettings::default()
    };
    let (weights, _, _) = run_cpi(settings, 4);
    for (k, w) in weights.iter().enumerate() {
        let n = k + 1;
        for (i, &v) in w.iter().enumerate() {
            let want = if i <= n { 1.0 / (n as f32 + 1.0) } else { 0.0 };
            assert!(
                (v - want).abs() < 1e-6,
                "iteration {n}: weight {i} is {v}, not {want}"
            );
        }
    }
}

#[test]
fn a_fixed_step_decays_the_old_classifiers_geometrically() {
    let settings = CpiSettings {
        episodes: 4,
        steps: 1,
        eta: 0.25,
        advantage: AdvantageSource::Current,
        states: 2,
        ..CpiSettings::default()
    };
    let (weights, _, _) = run_cpi(settings, 3);
    let w = weights.last().unwrap();
    let want = [0.75f32.powi(3), 0.25 * 0.75f32.powi(2), 0.25 * 0.75, 0.25];
    for (i, (&v, &x)) in w.iter().zip(&want).enumerate() {
        assert!((v - x).abs() < 1e-6, "weight {i} is {v}, not {x}");
    }
}

#[test]
fn the_current_policys_q_is_its_own_roll_out_cost() {
    let (task, _, policy) = setup(2);
    let Architecture::Mixture(mc) = policy.architecture() else {
        panic!("a mixture")
    };
    let base = mc.base.build::<f32>().unwrap();
    // Sharp logits make every sample the greedy action, so the roll-out can be checked by a
    // greedy loop written here.
    let mut params = policy.init_params(3);
    let d = base.num_params();
    for v in mc.slot_mut(&mut params, d, 0) {
        *v *= 300.0;
    }
    let actor = NnActor {
        policy: policy.as_ref(),
        params: &params,
    };
    let rec = Record::default();
    let trajs = rollout(&task, Some(&actor), &[2, 3], RollIn::Greedy, rec, 1, 1).unwrap();
    let mut branches = Vec::new();
    let mut want = Vec::new();
    for t in &trajs {
        let mut s = task.reset(t.instance, t.reset_seed);
        for &taken in &t.actions {
            let mut legal = vec![false; task.num_actions()];
            task.legal(&s, &mut legal);
            for a in (0..legal.len()).filter(|&a| legal[a]) {
                branches.push((s.clone(), a));
                let mut copy = s.clone();
                let mut cost = task.step(&mut copy, a).unwrap();
                while !task.is_done(&copy) {
                    let mut obs = vec![0.0; task.obs_dim()];
                    task.observe(&copy, &mut obs);
                    let mut l = vec![false; task.num_actions()];
                    task.legal(&copy, &mut l);
                    let obs = Array2::from_shape_vec((1, obs.len()), obs).unwrap();
                    let mask = Array2::from_shape_vec((1, l.len()), l.clone()).unwrap();
                    let slot = mc.slot(&params, d, 0);
                    let mut st = base.start(slot, 1, None).unwrap();
                    let dist = base
                        .step(slot, &mut st, obs.view(), Some(mask.view()))
                        .unwrap();
                    let p = probs(&dist);
                    let p: Vec<f32> = p.iter().copied().collect();
                    cost += task.step(&mut copy, argmax_legal(&p, &l)).unwrap();
                }
                want.push(cost);
            }
            task.step(&mut s, taken).unwrap();
        }
    }
    assert!(want.iter().any(|&c| c > 0.0), "{want:?}");
    for threads in [1, 3] {
        let got = policy_cost_to_go(&task, &actor, branches.clone(), 9, threads).unwrap();
        assert_eq!(got, want, "{threads} threads");
    }
}

#[test]
fn current_advantages_need_a_reactive_policy_and_discrete_actions() {
    let task = parsing_task(FeatureSet::paper_mlp(), 4, &TREES);
    let cfg = TrainConfig {
        policy: PolicyKind::Gru { hidden: 4 },
        iterations: 2,
        threads: 1,
        ..TrainConfig::for_algo(Algo::Cpi)
    }
    .check()
    .unwrap();
    let arch = cfg
        .algo
        .trained_architecture(cfg.policy.architecture(&task).unwrap(), 2);
    let policy = arch.build::<f32>().unwrap();
    let mut params = policy.init_params(1);
    let mut learner = Cpi::new(&CpiSettings::default()).unwrap();
    let ctx = Ctx {
        task: &task,
        policy: policy.as_ref(),
        cfg: &cfg,
        iteration: 1,
        seed: 1,
    };
    let e = learner
        .iterate(&ctx, &mut params)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("advantage = \"expert\""), "{e}");
    // With the expert's advantages a recurrent mixture trains.
    let expert = CpiSettings {
        advantage: AdvantageSource::Expert,
        episodes: 4,
        steps: 1,
        ..CpiSettings::default()
    };
    let mut learner = Cpi::new(&expert).unwrap();
    learner.iterate(&ctx, &mut params).unwrap();
}

/// `train --env CartPole-v1` with the shipped DQN expert and `args`, writing `out`.
fn train_cartpole(args: &[&str], out: &std::path::Path) -> std::process::Output {
    let expert = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/experts/cartpole-v1-dqn.json"
    );
    std::process::Command::new(env!("CARGO_BIN_EXE_aggrevated"))
        .args(["train", "--env", "CartPole-v1", "--expert", expert])
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// `train --algo ALGO --policy mlp` (MLP[8]) on CartPole for `iterations` with K = 4 into
/// `dir/m.model`; its `--json` line and its model file.
fn train_mixture(
    algo: &str,
    iterations: &str,
    dir: &std::path::Path,
) -> (serde_json::Value, Model) {
    let args = [
        "--algo",
        algo,
        "--policy",
        "mlp",
        "--set",
        "policy.hidden=[8]",
    ];
    let run = ["--iterations", iterations, "--episodes", "4", "--json"];
    let o = train_cartpole(&[&args[..], &run].concat(), &dir.join("m.model"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["algo"], algo);
    (v, Model::load(&dir.join("m.model")).unwrap())
}

#[test]
fn cpi_trains_on_cartpole_through_train_and_saves_its_mixture() {
    let dir = std::env::temp_dir().join(format!("aggrevated-cpi-{}", std::process::id()));
    let (v, model) = train_mixture("cpi", "3", &dir);
    assert_eq!(v["config"]["algo"]["advantage"], "current");
    let best = v["best_iteration"].as_u64().unwrap() as usize;
    let Architecture::Mixture(mc) = &model.header.architecture else {
        panic!("{:?}", model.header.architecture)
    };
    assert_eq!(
        mc.slots, 4,
        "the initial policy and one classifier per iteration"
    );
    // The kept policy is the mixture of its iteration: best + 1 classifiers of equal weight.
    let w = mc.weights(&model.params);
    for (i, &x) in w.iter().enumerate() {
        let want = if i <= best {
            1.0 / (best as f32 + 1.0)
        } else {
            0.0
        };
        assert!((x - want).abs() < 1e-6, "best {best}: weight {i} is {x}");
    }
    // Its size follows the iterations, so a resume that changes them is refused, saying why.
    let resume = [
        "--algo",
        "cpi",
        "--policy",
        "mlp",
        "--set",
        "policy.hidden=[8]",
    ];
    let more = ["--iterations", "5", "--episodes", "4", "--resume"];
    let o = train_cartpole(&[&resume[..], &more].concat(), &dir.join("m.model"));
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("a slot per iteration: 6 here"), "{e}");
    // A recurrent policy with the default (current) advantages is refused, naming the fix.
    let gru = [
        "--algo",
        "cpi",
        "--policy",
        "gru",
        "--iterations",
        "1",
        "--episodes",
        "2",
    ];
    let o = train_cartpole(&gru, &dir.join("g.model"));
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("advantage = \"expert\""), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_logit_mixture_is_the_softmax_of_its_slots_weighted_logits() {
    let task = parsing_task(FeatureSet::paper_mlp(), 4, &TREES);
    let base = PolicyKind::Mlp { hidden: vec![6] }
        .architecture(&task)
        .unwrap();
    let na = task.num_actions();
    // Weights need not sum to 1; a weight of 0 leaves its slot out.
    let weights = [1.0f32, 0.7, 0.0, 2.0];
    let (mix, single, params) = mixture_by(Combine::Logits, base, &weights);
    let d = single.num_params();
    let b = batch(single.obs_dim(), na);
    let Architecture::Mixture(mc) = mix.architecture() else {
        panic!("a mixture")
    };
    let got = probs(&mix.forward(&params, &b).unwrap().dist);
    let slots: Vec<Array3<f32>> = (0..weights.len())
        .map(
            |i| match single.forward(mc.slot(&params, d, i), &b).unwrap().dist {
                DistBatch::Categorical { log_probs, .. } => log_probs,
                DistBatch::Gaussian { .. } => panic!("categorical"),
            },
        )
        .collect();
    for (e, &len) in b.lengths.iter().enumerate() {
        for s in 0..len {
            let legal: Vec<usize> = (0..na)
                .filter(|&a| slots[0][[s, e, a]].is_finite())
                .collect();
            let logit = |a: usize| -> f64 {
                (0..weights.len())
                    .filter(|&i| weights[i] > 0.0)
                    .map(|i| weights[i] as f64 * slots[i][[s, e, a]] as f64)
                    .sum()
            };
            let z: f64 = legal.iter().map(|&a| logit(a).exp()).sum();
            for a in 0..na {
                let want = if legal.contains(&a) {
                    logit(a).exp() / z
                } else {
                    0.0
                };
                let err = (got[[s, e, a]] as f64 - want).abs();
                assert!(
                    err < 1e-5,
                    "step {s} episode {e} action {a}: {} against {want}",
                    got[[s, e, a]]
                );
            }
        }
    }
    // Negative weights are refused; weights that do not sum to 1 are not.
    let (mix, single, params) = mixture_by(Combine::Logits, mc.base.as_ref().clone(), &[1.0, -0.1]);
    let b = batch(single.obs_dim(), na);
    let e = mix.forward(&params, &b).err().unwrap().to_string();
    assert!(e.contains("weight 1 is -0.1"), "{e}");
}

#[test]
fn boosting_adds_a_regressor_of_the_expert_advantages_at_weight_eta() {
    let task = parsing_task(FeatureSet::paper_mlp(), 4, &TREES);
    let cfg = TrainConfig {
        policy: PolicyKind::Mlp { hidden: vec![16] },
        iterations: 3,
        threads: 1,
        ..TrainConfig::for_algo(Algo::Boosting)
    }
    .check()
    .unwrap();
    let arch = cfg
        .algo
        .trained_architecture(cfg.policy.architecture(&task).unwrap(), 3);
    let policy = arch.build::<f32>().unwrap();
    let Architecture::Mixture(mc) = policy.architecture() else {
        panic!("boosting trains a mixture")
    };
    assert_eq!((mc.slots, mc.combine), (4, Combine::Logits));
    let base = mc.base.build::<f32>().unwrap();
    let d = base.num_params();
    let settings = BoostingSettings {
        episodes: TREES.len(),
        eta: 0.5,
        steps: 400,
        adam: aggrevated::nn::AdamConfig {
            lr: 0.01,
            ..BoostingSettings::default().adam
        },
    };
    let mut params = policy.init_params(1);
    let mut learner = Boosting::new(&settings).unwrap();
    for iteration in 1..=2 {
        let ctx = Ctx {
            task: &task,
            policy: policy.as_ref(),
            cfg: &cfg,
            iteration,
            seed: 7 + iteration as u64,
        };
        let before = params.clone();
        let stats = learner.iterate(&ctx, &mut params).unwrap();
        assert!(stats.skipped.is_none(), "{stats:?}");
        let w = mc.weights(&params);
        for (i, &x) in w.iter().enumerate() {
            let want = match i {
                0 => 1.0,
                i if i <= iteration => 0.5,
                _ => 0.0,
            };
            assert_eq!(x, want, "iteration {iteration}: weight {i}");
        }
        assert_eq!(
            mc.slot(&params, d, 0),
            mc.slot(&before, d, 0),
            "the initial policy stays"
        );
        if iteration > 1 {
            continue;
        }
        // The regressor's centred logits reproduce the centred -A* on the states it was fitted
        // on: the expert's roll-in states replayed from the learner's own trajectories.
        let actor = NnActor {
            policy: policy.as_ref(),
            params: &before,
        };
        let rec = Record {
            expert_q: true,
            expert_action: false,
        };
        let instances = ctx.sample_instances(TREES.len(), 0);
        let trajs = rollout(
            &task,
            Some(&actor),
            &instances,
            RollIn::Mixture { alpha: 0.0 },
            rec,
            ctx.seed,
            1,
        )
        .unwrap();
        let refs: Vec<_> = trajs.iter().collect();
        let eb = aggrevated::imitation::policy::episode_batch(&refs, false).unwrap();
        let adv =
            aggrevated::imitation::policy::advantages(&refs, task.num_actions(), 0.0).unwrap();
        let t = base.forward(mc.slot(&params, d, 1), &eb).unwrap();
        let (fit, _) = t.dist.centered_squared_error(&(-&adv), &t.lengths).unwrap();
        let t0 = base.forward(&base.init_params(ctx.seed), &eb).unwrap();
        let (start, _) = t0
            .dist
            .centered_squared_error(&(-&adv), &t0.lengths)
            .unwrap();
        assert!(
            fit < 0.05 * start,
            "the fit fell from {start} to only {fit}"
        );
    }
}

#[test]
fn boosting_trains_on_cartpole_through_train() {
    let dir = std::env::temp_dir().join(format!("aggrevated-boosting-{}", std::process::id()));
    let (v, model) = train_mixture("boosting", "2", &dir);
    assert_eq!(v["config"]["algo"]["eta"], 1.0);
    let Architecture::Mixture(mc) = &model.header.architecture else {
        panic!("{:?}", model.header.architecture)
    };
    assert_eq!((mc.slots, mc.combine), (3, Combine::Logits));
    let _ = std::fs::remove_dir_all(&dir);
}
