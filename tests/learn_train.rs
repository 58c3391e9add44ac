//! Every learner on a small synthetic parsing problem whose tokens reveal their class (digit,
//! operator, relation): the imitation learners must learn to parse it, the random baseline
//! must not, and runs are reproducible from the config and seed.

use aggrevated::imitation::config::{AggrevatedSettings, NaturalSettings, SlSettings};
use aggrevated::imitation::train::{with_threads, Checkpoint, Splits, TrainOptions};
use aggrevated::imitation::{train, Algo, AlgoConfig, AlphaSchedule, PolicyKind, TrainConfig};
use aggrevated::imitation::{CheckedConfig, TrainOutcome};
use aggrevated::nn::Policy;
use aggrevated::parsing::tree::DepTree;
use aggrevated::parsing::ArcEager;
use aggrevated::parsing::{FeatureSet, ParseInstance, ParsingTask};
use ndarray::Array2;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

const DIGIT: usize = 0;
const PLUS: usize = 1;
const MINUS: usize = 2;
const EQUALS: usize = 3;

/// Tokens of `t1 op t2 op ... = u1 op ...` (terms of one or two digits) and the
/// operator-headed tree of CONVERSION.md: the last lowest-precedence operator heads its two
/// sides, a multi-digit number is headed by its first digit.
fn equation(rng: &mut StdRng) -> (Vec<usize>, Vec<usize>) {
    let mut classes = Vec::new();
    let side = |rng: &mut StdRng, classes: &mut Vec<usize>| {
        let terms = rng.random_range(1..=3);
        for i in 0..terms {
            if i > 0 {
                classes.push(if rng.random::<bool>() { PLUS } else { MINUS });
            }
            for _ in 0..rng.random_range(1..=2) {
                classes.push(DIGIT);
            }
        }
    };
    side(rng, &mut classes);
    classes.push(EQUALS);
    side(rng, &mut classes);
    let mut heads = vec![0; classes.len()];
    let root = head_of(&classes, 0, classes.len(), &mut heads);
    heads[root] = 0;
    (classes, heads)
}

/// Heads tokens `lo..hi` (0-based) and returns the 0-based index of the span's head.
fn head_of(c: &[usize], lo: usize, hi: usize, heads: &mut [usize]) -> usize {
    for level in [[EQUALS, EQUALS], [PLUS, MINUS]] {
        if let Some(op) = (lo..hi).rev().find(|&i| level.contains(&c[i])) {
            let l = head_of(c, lo, op, heads);
            let r = head_of(c, op + 1, hi, heads);
            heads[l] = op + 1;
            heads[r] = op + 1;
            return op;
        }
    }
    for h in &mut heads[lo + 1..hi] {
        *h = lo + 1;
    }
    lo
}

fn tasks(seed: u64) -> (ParsingTask, ParsingTask, ParsingTask) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut make = |count: usize| {
        let inst = (0..count)
            .map(|k| {
                let (classes, heads) = equation(&mut rng);
                let n = classes.len();
                let mut a = Array2::zeros((n, 4));
                for (i, &c) in classes.iter().enumerate() {
                    a[[i, c]] = 1.0;
                }
                ParseInstance::new(
                    format!("eq{k}"),
                    a,
                    None,
                    DepTree::new(heads, None).unwrap(),
                )
                .unwrap()
            })
            .collect();
        ParsingTask::new(ArcEager::unlabelled(), inst, FeatureSet::paper_mlp()).unwrap()
    };
    (make(150), make(40), make(40))
}

/// The test's settings: K = 20, expert weight 0.5 decaying by 0.7, behaviour cloning for half
/// the run (SL-RL), 5 DAgger steps, and Adam at 1e-2 for every learner that reads the shared
/// Adam settings (REINFORCE and SL-RL's REINFORCE phase keep their own default).
fn config(algo: Algo, policy: PolicyKind, iterations: usize) -> TrainConfig {
    let mut c = TrainConfig {
        policy,
        iterations,
        seed: 3,
        threads: 2,
        ..TrainConfig::for_algo(algo)
    };
    let alpha = AlphaSchedule {
        initial: 0.5,
        decay: 0.7,
    };
    let lr = 1e-2;
    match &mut c.algo {
        AlgoConfig::Aggrevated(s) => {
            s.alpha = alpha;
            s.adam.lr = lr;
        }
        AlgoConfig::AggrevatedNatural(s) => s.alpha = alpha,
        AlgoConfig::Sl(s) => s.adam.lr = lr,
        AlgoConfig::SlRl(s) => {
            s.sl_iterations = iterations / 2;
            s.adam.lr = lr;
        }
        AlgoConfig::Rl(_) | AlgoConfig::Tnpg(_) | AlgoConfig::Random(_) => {}
        AlgoConfig::Dagger(s) => {
            s.alpha = alpha;
            s.steps = 5;
            s.adam.lr = lr;
        }
        AlgoConfig::Aggrevate(s) => {
            s.alpha = alpha;
            s.steps = 5;
            s.adam.lr = lr;
        }
        AlgoConfig::Cpi(s) => {
            s.steps = 5;
            s.adam.lr = lr;
        }
        AlgoConfig::Boosting(s) => {
            s.steps = 5;
            s.adam.lr = lr;
        }
        AlgoConfig::Npg(_) => {}
    }
    if algo != Algo::Random {
        c.algo.set_episodes(20).unwrap();
    }
    c
}

fn aggrevated(c: &mut TrainConfig) -> &mut AggrevatedSettings {
    match &mut c.algo {
        AlgoConfig::Aggrevated(s) => s,
        other => panic!("not aggrevated: {other:?}"),
    }
}

fn natural(c: &mut TrainConfig) -> &mut NaturalSettings {
    match &mut c.algo {
        AlgoConfig::AggrevatedNatural(s) => s,
        other => panic!("not aggrevated-natural: {other:?}"),
    }
}

fn sl(c: &mut TrainConfig) -> &mut SlSettings {
    match &mut c.algo {
        AlgoConfig::Sl(s) => s,
        other => panic!("not sl: {other:?}"),
    }
}

/// Sets the entropy bonus of the learners that read one (the AggreVaTeDs).
fn set_entropy(c: &mut TrainConfig, tau: f64) {
    match &mut c.algo {
        AlgoConfig::Aggrevated(s) => s.entropy = tau,
        AlgoConfig::AggrevatedNatural(s) => s.entropy = tau,
        AlgoConfig::Aggrevate(s) => s.entropy = tau,
        _ => {}
    }
}

/// Sets the input dropout of the learners that read one.
fn set_input_dropout(c: &mut TrainConfig, p: f64) {
    match &mut c.algo {
        AlgoConfig::Aggrevated(s) => s.input_dropout = p,
        AlgoConfig::Sl(s) => s.input_dropout = p,
        AlgoConfig::SlRl(s) => s.input_dropout = p,
        AlgoConfig::Dagger(s) => s.input_dropout = p,
        AlgoConfig::Aggrevate(s) => s.input_dropout = p,
        other => panic!("no input dropout: {other:?}"),
    }
}

/// The configured policy for this task's dimensions.
fn policy_for(cfg: &CheckedConfig, task: &ParsingTask) -> Box<dyn Policy<f32>> {
    cfg.policy
        .architecture(task)
        .unwrap()
        .build::<f32>()
        .unwrap()
}

/// `train` on (train, validation, test) tasks, without a per-iteration observer.
fn fit(
    (train_task, validation, test): (&ParsingTask, &ParsingTask, &ParsingTask),
    cfg: &CheckedConfig,
    policy: &dyn Policy<f32>,
    init: Vec<f32>,
    opts: &TrainOptions,
) -> aggrevated::Result<TrainOutcome> {
    let splits = Splits {
        train: train_task,
        train_scored: train_task,
        validation,
        test,
    };
    train(cfg, policy, init, splits, opts, |_| {})
}

fn run(cfg: TrainConfig) -> aggrevated::imitation::TrainOutcome {
    let (tr, va, te) = tasks(11);
    let cfg = cfg.check().unwrap();
    let policy = cfg
        .policy
        .architecture(&tr)
        .unwrap()
        .build::<f32>()
        .unwrap();
    let init = policy.init_params(cfg.seed);
    fit(
        (&tr, &va, &te),
        &cfg,
        policy.as_ref(),
        init,
        &TrainOptions::default(),
    )
    .unwrap()
}

/// Each imitation learner, over five seeds: single runs vary with the seed (natural gradient:
/// 0.966, 0.994, 0.922, 0.992, 0.992 validation UAS when this was written), so the test
/// bounds the mean and the worst run.
#[test]
fn imitation_learners_learn_to_parse() {
    let mlp = PolicyKind::Mlp { hidden: vec![32] };
    for algo in [
        Algo::Aggrevated,
        Algo::AggrevatedNatural,
        Algo::Sl,
        Algo::Dagger,
        Algo::Aggrevate,
    ] {
        let runs: Vec<_> = (1..=5)
            .map(|seed| {
                let mut cfg = config(algo, mlp.clone(), 80);
                cfg.seed = seed;
                // See `plain_eq7_with_adam_stalls`: Eq. 7 with Adam (and AggreVaTe on its loss) needs the entropy bonus.
                set_entropy(
                    &mut cfg,
                    if matches!(algo, Algo::Aggrevated | Algo::Aggrevate) {
                        0.2
                    } else {
                        0.0
                    },
                );
                run(cfg)
            })
            .collect();
        let val: Vec<f64> = runs.iter().map(|o| o.validation).collect();
        let test: Vec<f64> = runs.iter().map(|o| o.test).collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let min = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min);
        println!("{}: validation {val:.3?} test {test:.3?}", algo.name());
        assert!(
            mean(&val) > 0.95,
            "{}: mean validation UAS {val:?}",
            algo.name()
        );
        assert!(
            mean(&test) > 0.93,
            "{}: mean test UAS {test:?}",
            algo.name()
        );
        assert!(
            min(&val) > 0.9,
            "{}: worst validation UAS {val:?}",
            algo.name()
        );
        assert!(runs.iter().all(|o| o.history.len() == 81));
    }
}

/// Eq. 7 with Adam saturates on a wrong action here (at "= d + d" it keeps RIGHT-ARC, whose
/// gradient pi (1 - pi) has vanished) and stalls at 0.913 validation UAS, whatever the
/// learning rate (1e-3 to 3e-2), beta2 (0.9 to 0.999), K (20 or 100) or alpha schedule we
/// tried; the natural gradient (0.989) and an entropy bonus of 0.2 (0.992) do not.
#[test]
fn plain_eq7_with_adam_stalls() {
    let mut cfg = config(Algo::Aggrevated, PolicyKind::Mlp { hidden: vec![32] }, 80);
    aggrevated(&mut cfg).entropy = 0.0;
    let out = run(cfg);
    println!(
        "aggrevated without entropy: validation {:.3}",
        out.validation
    );
    assert!(out.validation < 0.95, "{}", out.validation);
}

#[test]
fn seq2seq_aggrevated_learns_to_parse() {
    let mut cfg = config(
        Algo::Aggrevated,
        PolicyKind::Seq2Seq {
            hidden: 24,
            attention: false,
        },
        80,
    );
    aggrevated(&mut cfg).entropy = 0.2;
    let out = run(cfg);
    println!(
        "seq2seq aggrevated: validation {:.3} test {:.3}",
        out.validation, out.test
    );
    assert!(out.validation > 0.95, "validation UAS {}", out.validation);
}

#[test]
fn baselines_run_and_random_is_poor() {
    let random = run(config(Algo::Random, PolicyKind::Linear, 5));
    println!(
        "random: validation {:.3} test {:.3}",
        random.validation, random.test
    );
    assert!(random.validation < 0.6, "{}", random.validation);
    assert_eq!(random.history.len(), 1, "random trains nothing");
    let mlp = PolicyKind::Mlp { hidden: vec![32] };
    for algo in [Algo::Rl, Algo::SlRl] {
        let out = run(config(algo, mlp.clone(), 10));
        println!(
            "{}: validation {:.3} test {:.3}",
            algo.name(),
            out.validation,
            out.test
        );
        assert!(out.history.iter().all(|r| r.skipped.is_empty()));
        assert!(out.validation.is_finite() && out.validation > random.validation);
    }
}

#[test]
fn runs_are_reproducible() {
    let cfg = config(
        Algo::AggrevatedNatural,
        PolicyKind::Mlp { hidden: vec![16] },
        4,
    );
    let a = run(cfg.clone());
    let b = run(cfg.clone());
    assert_eq!(a.best_params, b.best_params);
    let mut other = cfg;
    other.seed = 4;
    assert_ne!(run(other).best_params, a.best_params);
}

/// `with_threads` bounds Rayon's loops, and a natural-gradient run (its per-episode scores and
/// its solve run in them) is the same in a pool of one thread as in a pool of three.
#[test]
fn thread_pools_bound_rayon_and_leave_runs_unchanged() {
    for n in [1, 3] {
        assert_eq!(
            with_threads(n, || Ok(rayon::current_num_threads())).unwrap(),
            n
        );
    }
    let cfg = config(
        Algo::AggrevatedNatural,
        PolicyKind::Mlp { hidden: vec![16] },
        3,
    );
    let one = with_threads(1, || Ok(run(cfg.clone()))).unwrap();
    let three = with_threads(3, || Ok(run(cfg.clone()))).unwrap();
    assert_eq!(one.best_params, three.best_params);
}

#[test]
fn configs_are_checked_once() {
    let ok = TrainConfig::default();
    assert!(ok.clone().check().is_ok());
    let with = |f: &dyn Fn(&mut TrainConfig)| {
        let mut c = ok.clone();
        f(&mut c);
        c
    };
    for (bad, what) in [
        (
            TrainConfig {
                iterations: 0,
                ..ok.clone()
            },
            "iterations",
        ),
        (
            with(&|c| aggrevated(c).episodes = 0),
            "algo (aggrevated): episodes",
        ),
        (
            with(&|c| {
                aggrevated(c).alpha = AlphaSchedule {
                    initial: 1.5,
                    decay: 0.5,
                }
            }),
            "algo (aggrevated): alpha",
        ),
        (
            {
                let mut c = TrainConfig {
                    iterations: 10,
                    ..TrainConfig::for_algo(Algo::SlRl)
                };
                match &mut c.algo {
                    AlgoConfig::SlRl(s) => s.sl_iterations = 100,
                    _ => unreachable!(),
                }
                c
            },
            "algo (sl-rl): sl_iterations",
        ),
    ] {
        let e = bad.check().unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    }
    let lr = with(&|c| aggrevated(c).adam.lr = -1.0);
    assert!(lr.check().unwrap_err().to_string().contains("adam"));
    let wd = with(&|c| aggrevated(c).weight_decay = -1.0);
    assert!(wd.check().unwrap_err().to_string().contains("weight_decay"));
    let steps = with(&|c| aggrevated(c).steps = 0);
    let e = steps.check().unwrap_err().to_string();
    assert!(e.contains("algo (aggrevated): steps"), "{e}");
    let mut natural_steps = TrainConfig::for_algo(Algo::AggrevatedNatural);
    natural(&mut natural_steps).steps = 0;
    let e = natural_steps.check().unwrap_err().to_string();
    assert!(e.contains("algo (aggrevated-natural): steps"), "{e}");
    for p in [-0.1, 1.0, f64::NAN] {
        let d = with(&|c| aggrevated(c).input_dropout = p);
        assert!(d.check().unwrap_err().to_string().contains("input_dropout"));
    }
    let mut kl = TrainConfig::for_algo(Algo::AggrevatedNatural);
    natural(&mut kl).natural.max_kl = 0.0;
    assert!(kl.check().unwrap_err().to_string().contains("natural"));
}

/// Each algorithm's `[algo]` section holds only its own keys: a key of another algorithm's
/// (which `algo_reads` used to let through and ignore) is an error naming its line, and so is
/// a key no algorithm reads; a bare `algo = "NAME"` still reads as `[algo] name`.
#[test]
fn algo_sections_hold_only_their_own_keys() {
    use aggrevated::imitation::ConfigFile;
    let read = |text: &str| {
        ConfigFile::parse("t.toml", text)
            .unwrap()
            .train_config(None)
    };
    // Each algorithm reads its own keys.
    for (algo, key) in [
        ("aggrevated", "steps = 4"),
        ("aggrevated", "entropy = 0.1"),
        ("aggrevated-natural", "steps = 2"),
        ("sl", "input_dropout = 0.1"),
        ("sl-rl", "sl_iterations = 5"),
        ("rl", "lr_final = 0.5"),
        ("dagger", "steps = 3"),
        ("aggrevate", "entropy = 0.1"),
        ("aggrevate", "steps = 3"),
    ] {
        let c = read(&format!(
            "iterations = 10\n[algo]\nname = \"{algo}\"\n{key}\n"
        ))
        .unwrap_or_else(|e| panic!("{algo} {key}: {e}"));
        assert_eq!(c.algo().name(), algo);
        assert_ne!(c.algo, AlgoConfig::default_for(c.algo()), "{algo} {key}");
    }
    // Not another's.
    for (algo, key) in [
        ("sl", "entropy = 0.1"),
        ("sl", "steps = 2"),
        ("rl", "input_dropout = 0.1"),
        ("rl", "alpha = { initial = 0.5, decay = 0.5 }"),
        ("aggrevated", "sl_iterations = 5"),
        ("aggrevated", "natural = { lambda = 2.0 }"),
        ("aggrevated-natural", "adam = { lr = 0.1 }"),
        ("dagger", "entropy = 0.1"),
        ("aggrevate", "sl_iterations = 5"),
        ("sl-rl", "steps = 2"),
        ("random", "episodes = 8"),
        ("aggrevated", "queue = 3"),
    ] {
        let e = read(&format!(
            "iterations = 10\n[algo]\nname = \"{algo}\"\n{key}\n"
        ))
        .unwrap_err()
        .to_string();
        let name = key.split(' ').next().unwrap();
        assert!(
            e.starts_with(&format!("t.toml:4: algo.{name}: unknown field `{name}`")),
            "{algo} {key}: {e}"
        );
    }
    // An unknown key at the top level too.
    let e = read("iterations = 10\nepisodes = 8\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("t.toml:2: episodes: unknown field `episodes`"),
        "{e}"
    );
    // The bare name.
    let c = read("algo = \"dagger\"\n").unwrap();
    assert_eq!(c, TrainConfig::for_algo(Algo::Dagger));
}

/// `[parsing.features]` may give some of its keys, is left out of written configs when empty
/// (so older configs keep their model headers and cache keys), and is checked before training.
#[test]
fn feature_overrides_read_in_part_and_checked() {
    use aggrevated::algebra::experiment::ParserConfig;
    use aggrevated::imitation::ConfigFile;
    use aggrevated::parsing::FeatureOverrides;
    let read = |text: &str| ParserConfig::from_file(ConfigFile::parse("t.toml", text)?, None);
    let plain = serde_json::to_string(&ParserConfig::default()).unwrap();
    assert!(!plain.contains("features"), "{plain}");
    let c = read("[parsing.features]\nbuffer = 6\nprevious_action = true\n").unwrap();
    assert_eq!(
        c.parsing.features,
        FeatureOverrides {
            buffer: Some(6),
            previous_action: true,
            ..FeatureOverrides::default()
        }
    );
    let toml = toml::to_string(&c).unwrap();
    assert_eq!(read(&toml).unwrap(), c, "{toml}");
    assert!(c.check().is_ok());
    let e = read("[parsing.features]\nstack = 1\nqueue = 2\n").unwrap_err();
    assert!(e.to_string().contains("queue"), "{e}");
    let wide = read("[parsing.features]\narcs = 17\n").unwrap();
    let e = wide.check().unwrap_err().to_string();
    assert!(
        e.contains("features.arcs must be at most 16, got 17"),
        "{e}"
    );
}

/// Stopping after `k` iterations and resuming from the checkpoint gives the same run as going
/// straight through, for every learner that carries state.
#[test]
fn resume_gives_the_uninterrupted_run() {
    let (tr, va, te) = tasks(11);
    let dir = std::env::temp_dir().join(format!("aggrevated-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for algo in [
        Algo::Aggrevated,
        Algo::AggrevatedNatural,
        Algo::Dagger,
        Algo::Aggrevate,
        Algo::SlRl,
    ] {
        let full_cfg = config(algo, PolicyKind::Mlp { hidden: vec![8] }, 6);
        let checked = full_cfg.clone().check().unwrap();
        let policy = policy_for(&checked, &tr);
        let init = policy.init_params(checked.seed);
        let straight = fit(
            (&tr, &va, &te),
            &checked,
            policy.as_ref(),
            init.clone(),
            &TrainOptions::default(),
        )
        .unwrap();

        let path = dir.join(format!("{}.ckpt", algo.name()));
        let first = TrainConfig {
            iterations: 4,
            ..full_cfg.clone()
        }
        .check()
        .unwrap();
        let opts = TrainOptions {
            checkpoint: Some(path.clone()),
            checkpoint_every: 2,
            resume: None,
            timings: None,
            inputs: None,
        };
        fit(
            (&tr, &va, &te),
            &first,
            policy.as_ref(),
            init.clone(),
            &opts,
        )
        .unwrap();
        let ckpt = Checkpoint::load(&path).unwrap();
        assert_eq!(ckpt.iteration, 4);
        let resume = TrainOptions {
            checkpoint: None,
            checkpoint_every: 0,
            resume: Some(ckpt),
            timings: None,
            inputs: None,
        };
        let resumed = fit((&tr, &va, &te), &checked, policy.as_ref(), init, &resume).unwrap();
        assert_eq!(resumed.best_params, straight.best_params, "{}", algo.name());
        assert_eq!(resumed.best_iteration, straight.best_iteration);
        let strip = |h: &[aggrevated::imitation::IterationRecord]| {
            h.iter()
                .map(|r| (r.iteration, r.loss, r.validation, r.test, r.kl))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            strip(&resumed.history),
            strip(&straight.history),
            "{}",
            algo.name()
        );
    }
    // A checkpoint of another config is refused.
    let path = dir.join("aggrevated.ckpt");
    let other = TrainConfig {
        seed: 99,
        ..config(Algo::Aggrevated, PolicyKind::Mlp { hidden: vec![8] }, 6)
    }
    .check()
    .unwrap();
    let policy = other
        .policy
        .architecture(&tr)
        .unwrap()
        .build::<f32>()
        .unwrap();
    let opts = TrainOptions {
        resume: Some(Checkpoint::load(&path).unwrap()),
        ..TrainOptions::default()
    };
    let e = fit(
        (&tr, &va, &te),
        &other,
        policy.as_ref(),
        policy.init_params(1),
        &opts,
    )
    .unwrap_err();
    assert!(e.to_string().contains("another config"), "{e}");
    std::fs::write(dir.join("bad.ckpt"), "{").unwrap();
    assert!(Checkpoint::load(&dir.join("bad.ckpt"))
        .unwrap_err()
        .to_string()
        .contains("bad.ckpt:1"));
}

#[test]
fn weight_decay_shrinks_the_parameters() {
    let norm = |wd: f64| {
        let mut cfg = config(Algo::Sl, PolicyKind::Mlp { hidden: vec![16] }, 10);
        sl(&mut cfg).weight_decay = wd;
        cfg.eval_every = 10;
        let out = run(cfg);
        // The last iteration's parameters are not returned; the best ones are. Compare the
        // best, which both runs pick from the same iterations (0 and 10).
        (
            out.best_iteration,
            out.best_params
                .iter()
                .map(|p| (*p as f64).powi(2))
                .sum::<f64>()
                .sqrt(),
        )
    };
    let (it0, plain) = norm(0.0);
    let (it1, decayed) = norm(5.0);
    assert_eq!(
        (it0, it1),
        (10, 10),
        "both runs must select the trained policy"
    );
    println!("parameter norm: {plain:.3} without decay, {decayed:.3} with");
    assert!(decayed < 0.9 * plain, "{decayed} vs {plain}");
}

/// More Adam steps per AggreVaTeD iteration: the same first iteration's loss (same start),
/// a different run after it, and still reproducible.
#[test]
fn aggrevated_steps_per_iteration_are_taken() {
    let base = |steps| {
        let mut c = config(Algo::Aggrevated, PolicyKind::Mlp { hidden: vec![16] }, 4);
        aggrevated(&mut c).steps = steps;
        c
    };
    let one = run(base(1));
    let four = run(base(4));
    let again = run(base(4));
    assert_eq!(four.best_params, again.best_params);
    let losses = |o: &aggrevated::imitation::TrainOutcome| -> Vec<f64> {
        o.history.iter().filter_map(|r| r.loss).collect()
    };
    let (l1, l4) = (losses(&one), losses(&four));
    assert_eq!(l1.len(), 4);
    assert_eq!(l1[0], l4[0]);
    assert_ne!(l1[1..], l4[1..]);
}

/// More natural steps per iteration: the same first loss and gradient (same start), a
/// different run after it, a larger KL per iteration (the steps' sum), and reproducible.
#[test]
fn natural_steps_per_iteration_are_taken() {
    let base = |steps| {
        let mut c = config(
            Algo::AggrevatedNatural,
            PolicyKind::Mlp { hidden: vec![16] },
            4,
        );
        natural(&mut c).steps = steps;
        c
    };
    let one = run(base(1));
    let three = run(base(3));
    let again = run(base(3));
    assert_eq!(three.best_params, again.best_params);
    let col = |o: &aggrevated::imitation::TrainOutcome,
               f: fn(&aggrevated::imitation::IterationRecord) -> Option<f64>| {
        o.history.iter().filter_map(f).collect::<Vec<f64>>()
    };
    let (l1, l3) = (col(&one, |r| r.loss), col(&three, |r| r.loss));
    assert_eq!(l1.len(), 4);
    assert_eq!(l1[0], l3[0]);
    assert_ne!(l1[1..], l3[1..]);
    let (k1, k3) = (col(&one, |r| r.kl), col(&three, |r| r.kl));
    assert!(k3[0] > k1[0], "{k3:?} vs {k1:?}");
}

/// With `average` beta, the policy evaluated and kept is the moving average of the iterates,
/// while the iterates themselves are those of the run without averaging; a resumed averaged
/// run continues the same average.
#[test]
fn averaging_keeps_the_moving_average_of_the_iterates() {
    let (tr, va, te) = tasks(11);
    let dir = std::env::temp_dir().join(format!("aggrevated-average-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let policy_kind = PolicyKind::Mlp { hidden: vec![8] };
    let base = config(Algo::Aggrevated, policy_kind, 3);
    let checked = base.clone().check().unwrap();
    let policy = policy_for(&checked, &tr);
    let init = policy.init_params(checked.seed);
    let run_to = |cfg: TrainConfig, name: &str, resume: Option<Checkpoint>| {
        let path = dir.join(name);
        let opts = TrainOptions {
            checkpoint: Some(path.clone()),
            checkpoint_every: 1,
            resume,
            timings: None,
            inputs: None,
        };
        let out = fit(
            (&tr, &va, &te),
            &cfg.check().unwrap(),
            policy.as_ref(),
            init.clone(),
            &opts,
        )
        .unwrap();
        (out, Checkpoint::load(&path).unwrap())
    };
    // The iterates without averaging, after 1, 2 and 3 iterations.
    let iterates: Vec<Vec<f32>> = (1..=3)
        .map(|n| {
            let cfg = TrainConfig {
                iterations: n,
                ..base.clone()
            };
            run_to(cfg, &format!("plain{n}.ckpt"), None).1.params
        })
        .collect();
    let beta = 0.6f32;
    let averaged_cfg = TrainConfig {
        average: beta as f64,
        ..base.clone()
    };
    let (out, ckpt) = run_to(averaged_cfg.clone(), "avg.ckpt", None);
    assert_eq!(
        ckpt.params, iterates[2],
        "averaging does not change the learner"
    );
    let mut want = init.clone();
    let mut averages = Vec::new();
    for theta in &iterates {
        for (a, &p) in want.iter_mut().zip(theta) {
            *a = beta * *a + (1.0 - beta) * p;
        }
        averages.push(want.clone());
    }
    assert_eq!(ckpt.averaged.as_ref(), Some(&want));
    assert_ne!(want, iterates[2]);
    // The kept policy is one of the averages (or the initial policy), never a raw iterate.
    let kept = &out.best_params;
    assert!(
        kept == &init || averages.contains(kept),
        "best iteration {}",
        out.best_iteration
    );
    // Resumed after two iterations, the averaged run ends where the straight one did.
    let (_, two) = run_to(
        TrainConfig {
            iterations: 2,
            ..averaged_cfg.clone()
        },
        "avg2.ckpt",
        None,
    );
    let (resumed, end) = run_to(averaged_cfg, "avg-resumed.ckpt", Some(two));
    assert_eq!(end.averaged, ckpt.averaged);
    assert_eq!(resumed.best_params, out.best_params);
    // Out of range is refused before training.
    for bad in [1.0, -0.1, f64::NAN] {
        let cfg = TrainConfig {
            average: bad,
            ..base.clone()
        };
        assert!(cfg.check().unwrap_err().to_string().contains("average"));
    }
}

/// The cosine schedule: the configured rate at iteration 1, `lr_final` times it at the last;
/// the first update is the constant schedule's, the later ones are not.
#[test]
fn the_learning_rate_follows_its_cosine() {
    let mut cfg = config(Algo::Sl, PolicyKind::Mlp { hidden: vec![16] }, 11);
    sl(&mut cfg).lr_final = 0.1;
    let checked = cfg.clone().check().unwrap();
    let schedule = |c: &CheckedConfig| match &c.algo {
        AlgoConfig::Sl(s) => c.schedule(s.lr_final, s.weight_decay),
        AlgoConfig::Aggrevated(s) => c.schedule(s.lr_final, s.weight_decay),
        other => panic!("{other:?}"),
    };
    let f: Vec<f64> = (1..=11).map(|n| schedule(&checked).lr_factor(n)).collect();
    assert!((f[0] - 1.0).abs() < 1e-12 && (f[10] - 0.1).abs() < 1e-12);
    assert!((f[5] - 0.55).abs() < 1e-12, "halfway: {}", f[5]);
    assert!(f.windows(2).all(|w| w[1] < w[0]));
    assert_eq!(
        schedule(&TrainConfig::default().check().unwrap()).lr_factor(7),
        1.0
    );

    let mut constant = cfg.clone();
    sl(&mut constant).lr_final = 1.0;
    let constant = run(constant);
    let cosine = run(cfg.clone());
    let loss = |o: &TrainOutcome, n: usize| o.history[n].loss.unwrap();
    // Losses are logged before each update: iteration 2's follows the one full-rate step.
    assert_eq!(loss(&constant, 1), loss(&cosine, 1));
    assert_eq!(loss(&constant, 2), loss(&cosine, 2));
    assert!((3..=11).any(|n| loss(&constant, n) != loss(&cosine, n)));
    assert_eq!(
        run(cfg.clone()).best_params,
        cosine.best_params,
        "reproducible"
    );

    for bad in [0.0, -0.5, 1.5, f64::NAN] {
        let mut c = cfg.clone();
        sl(&mut c).lr_final = bad;
        let e = c.check().unwrap_err();
        assert!(e.to_string().contains("lr_final"), "{e}");
    }
}

/// Input dropout zeroes about p of the feature values and scales the rest by 1 / (1 - p),
/// leaves a seq2seq policy's pointer positions alone, drops the encoder context too, and is
/// seeded.
#[test]
fn input_dropout_masks_features_not_pointers() {
    use aggrevated::imitation::policy::input_dropout;
    use aggrevated::nn::{Episode, EpisodeBatch, HeadConfig, Seq2SeqConfig};
    let (obs_dim, pointers, ctx_dim) = (40, 3, 30);
    let pol = Seq2SeqConfig {
        context_dim: ctx_dim,
        obs_dim,
        hidden: 4,
        head: HeadConfig::Categorical { actions: 4 },
        pointers,
        attention: false,
        embedding: None,
    }
    .build()
    .unwrap();
    let episodes: Vec<Episode<f32>> = [60usize, 50]
        .iter()
        .map(|&n| Episode {
            context: Some(Array2::from_shape_fn((n, ctx_dim), |(i, j)| {
                1.0 + (i * ctx_dim + j) as f32
            })),
            obs: Array2::from_shape_fn((n, obs_dim), |(i, j)| {
                if j < pointers {
                    (i % n) as f32
                } else {
                    1.0 + (i + j) as f32
                }
            }),
            legal: Some(Array2::from_elem((n, 4), true)),
        })
        .collect();
    let batch = EpisodeBatch::new(&episodes).unwrap();
    let p = 0.25;
    let dropped = |p: f64, seed: u64| {
        let mut b = batch.clone();
        input_dropout(&pol, &mut b, p, seed);
        b
    };
    let a = dropped(p, 9);
    assert_eq!(a.obs, dropped(p, 9).obs);
    assert_ne!(a.obs, dropped(p, 10).obs);
    assert_eq!(dropped(0.0, 9).obs, batch.obs);
    assert_eq!(a.lengths, batch.lengths);
    assert_eq!(a.legal, batch.legal);
    let mut counts = [(0usize, 0usize); 2];
    for (t, b, j) in ndarray::indices(batch.obs.dim()) {
        let (orig, new) = (batch.obs[[t, b, j]], a.obs[[t, b, j]]);
        if t >= batch.lengths[b] {
            assert_eq!(new, 0.0, "padding stays zero");
        } else if j < pointers {
            assert_eq!(new, orig, "pointer ({t}, {b}, {j}) changed");
        } else {
            counts[0].0 += 1;
            if new == 0.0 {
                counts[0].1 += 1;
            } else {
                assert!((new - orig / (1.0 - p as f32)).abs() <= 1e-4 * orig.abs());
            }
        }
    }
    let (c, ac) = (batch.context.as_ref().unwrap(), a.context.as_ref().unwrap());
    for (t, b, j) in ndarray::indices(c.seq.dim()) {
        if t < c.lengths[b] {
            counts[1].0 += 1;
            let (orig, new) = (c.seq[[t, b, j]], ac.seq[[t, b, j]]);
            if new == 0.0 {
                counts[1].1 += 1;
            } else {
                assert!((new - orig / (1.0 - p as f32)).abs() <= 1e-4 * orig.abs());
            }
        }
    }
    for (n, dropped) in counts {
        let share = dropped as f64 / n as f64;
        println!("dropped {dropped} of {n} ({share:.3})");
        assert!((share - p).abs() < 0.03, "dropped share {share}");
    }
}

/// With input dropout the learners train on perturbed inputs: AggreVaTeD's and DAgger's first
/// roll-in is the same as without (rollouts read clean inputs), their updates differ; SL's
/// too; every run is reproducible.
#[test]
fn input_dropout_changes_the_updates_reproducibly() {
    // Left out of written configs at 0, so configs from before it keep their model headers
    // and cache keys.
    let plain = serde_json::to_string(&TrainConfig::default()).unwrap();
    assert!(!plain.contains("input_dropout"), "{plain}");
    let mut set = TrainConfig::default();
    aggrevated(&mut set).input_dropout = 0.3;
    let json = serde_json::to_string(&set).unwrap();
    let mut back: TrainConfig = serde_json::from_str(&json).unwrap();
    assert_eq!((aggrevated(&mut back).input_dropout, back), (0.3, set));
    for algo in [Algo::Aggrevated, Algo::Sl, Algo::Dagger, Algo::Aggrevate] {
        let base = |p| {
            let mut c = config(algo, PolicyKind::Mlp { hidden: vec![16] }, 3);
            set_input_dropout(&mut c, p);
            if algo == Algo::Aggrevated {
                aggrevated(&mut c).steps = 2;
            }
            c
        };
        let clean = run(base(0.0));
        let dropped = run(base(0.3));
        let again = run(base(0.3));
        assert_eq!(dropped.best_params, again.best_params, "{algo:?}");
        assert_ne!(
            clean.history.last().unwrap().loss,
            dropped.history.last().unwrap().loss,
            "{algo:?}"
        );
        let first = |o: &TrainOutcome| o.history.iter().find_map(|r| r.loss);
        assert_ne!(first(&clean), first(&dropped), "{algo:?}");
        if algo != Algo::Sl {
            let cost = |o: &TrainOutcome| o.history.iter().find_map(|r| r.train_cost);
            assert_eq!(cost(&clean), cost(&dropped), "{algo:?}");
        }
    }
}
