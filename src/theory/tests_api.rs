//! The policy-improvement family's defining properties (src/theory/api/): each member's update
//! rule, determinism under a seed, monotone CPI and convergence with exact advantages.

use super::api::advantage::{expert_policy, AdvantageSource, Estimator, Reference};
use super::api::family::{self, ApiConfig};
use super::api::members::{weak_improvement, Aggrevate, Boosting, Cpi, CpiStep, Fit, Npg};
use super::api::policy::{classifier, compatible_fit, ipw_targets, softmax_into};
use super::dp::{argmin, evaluate, optimal, TabularPolicy};
use super::learner::Learner;
use super::mdp::{rng, TabularMdp};
use super::oracle::QOracle;

const EXACT: Estimator = Estimator::Exact;
const MC: Estimator = Estimator::MonteCarlo { rollouts: 4 };

fn source(reference: Reference, estimator: Estimator) -> AdvantageSource {
    AdvantageSource::new(reference, estimator).unwrap()
}

/// J(pi_i) for i = 0..=n.
fn costs(mdp: &TabularMdp, l: &mut dyn Learner, n: usize, seed: u64) -> Vec<f64> {
    let opt = optimal(mdp);
    let mut o = QOracle::new(&opt, 0.0, seed).unwrap();
    let mut r = rng(seed, 40);
    let mut out = vec![evaluate(mdp, l.policy()).v(0, mdp.start())];
    for _ in 0..n {
        l.episode(mdp, &mut o, &mut r).unwrap();
        out.push(evaluate(mdp, l.policy()).v(0, mdp.start()));
    }
    out
}

/// Every member, with the advantage source the CLI gives it.
fn members(mdp: &TabularMdp, est: Estimator) -> Vec<Box<dyn Learner>> {
    let opt = optimal(mdp);
    let o = QOracle::new(&opt, 0.0, 0).unwrap();
    let (expert, own) = (
        source(Reference::Expert, est),
        source(Reference::Current, est),
    );
    vec![
        Box::new(Aggrevate::new(mdp, &o, expert, 0.5, 0.5).unwrap()),
        Box::new(Cpi::new(mdp, own, CpiStep::Harmonic).unwrap()),
        Box::new(Boosting::new(mdp, expert, 1.0).unwrap()),
        Box::new(Npg::new(mdp, own, 1.0, Fit::AllActions).unwrap()),
        Box::new(Npg::new(mdp, own, 1.0, Fit::SampledIpw).unwrap()),
    ]
}

#[test]
fn aggrevate_data_set_is_the_union_of_every_iterations_examples() {
    let mdp = TabularMdp::tree(5, 2).unwrap();
    let opt = optimal(&mdp);
    let mut o = QOracle::new(&opt, 0.0, 0).unwrap();
    let mut l = Aggrevate::new(&mdp, &o, source(Reference::Expert, EXACT), 0.8, 0.7).unwrap();
    let expert = expert_policy(&mdp, &opt);
    let mut r = rng(1, 0);
    let mut parts = Vec::new();
    for i in 0..12 {
        let before = l.data().to_vec();
        l.episode(&mdp, &mut o, &mut r).unwrap();
        // Old examples stay as they were; the new ones are one roll-in's H visits.
        assert_eq!(&l.data()[..before.len()], &before[..]);
        let new = l.data()[before.len()..].to_vec();
        assert_eq!(new.len(), mdp.horizon());
        assert_eq!(l.sizes()[i], new.len());
        assert_eq!((new[0].h, new[0].s), (0, mdp.start()));
        for (k, e) in new.iter().enumerate() {
            assert_eq!(e.h, k);
            let v = opt.v(e.h, e.s);
            let want: Vec<f64> = opt.q_row(e.h, e.s).iter().map(|q| q - v).collect();
            assert_eq!(e.costs, want);
        }
        parts.extend(new);
        // Retrained on everything: the argmin of the summed costs at every seen (h, s).
        for e in l.data() {
            let mut sum = vec![0.0; 2];
            for d in l.data().iter().filter(|d| (d.h, d.s) == (e.h, e.s)) {
                sum.iter_mut().zip(&d.costs).for_each(|(x, c)| *x += c);
            }
            assert_eq!(l.learned().row(e.h, e.s)[argmin(&sum)], 1.0);
        }
        // The roll-in of iteration i + 1 mixes the expert in with beta0 * decay^(i + 1).
        let beta = 0.8 * 0.7f64.powi(i as i32 + 1);
        assert!((l.beta(i + 1) - beta).abs() < 1e-15);
        let (row, e, w) = (
            l.policy().row(0, 0),
            expert.row(0, 0),
            l.learned().row(0, 0),
        );
        for a in 0..2 {
            assert!((row[a] - (beta * e[a] + (1.0 - beta) * w[a])).abs() < 1e-15);
        }
    }
    assert_eq!(l.data(), &parts[..]);
    assert_eq!(l.data().len(), 12 * mdp.horizon());
    assert_eq!(
        l.learned(),
        &classifier(&TabularPolicy::uniform(&mdp), &parts)
    );
}

#[test]
fn cpi_harmonic_mixture_weighs_every_component_alike() {
    let mdp = TabularMdp::random(5, 3, 4, 1).unwrap();
    for n in [1, 2, 7] {
        let mut l = Cpi::new(&mdp, source(Reference::Current, EXACT), CpiStep::Harmonic).unwrap();
        costs(&mdp, &mut l, n, 3);
        let w = l.mixture().weights();
        assert_eq!(w.len(), n + 1);
        assert!(
            w.iter().all(|x| (x - 1.0 / (n + 1) as f64).abs() < 1e-12),
            "{w:?}"
        );
        // The kept policy is the state-wise sum of the weighted components.
        for h in 0..4 {
            for s in 0..5 {
                for a in 0..3 {
                    let mixed: f64 = l
                        .mixture()
                        .components()
                        .iter()
                        .zip(w)
                        .map(|(c, x)| x * c.row(h, s)[a])
                        .sum();
                    assert!((l.policy().row(h, s)[a] - mixed).abs() < 1e-12);
                }
            }
        }
    }
    let mut l = Cpi::new(&mdp, source(Reference::Current, EXACT), CpiStep::Fixed(0.3)).unwrap();
    costs(&mdp, &mut l, 3, 3);
    let want = [0.343, 0.3 * 0.49, 0.3 * 0.7, 0.3];
    let w = l.mixture().weights();
    assert!(
        w.iter().zip(want).all(|(x, y)| (x - y).abs() < 1e-12),
        "{w:?}"
    );
}

#[test]
fn cpi_with_exact_advantages_never_gets_worse() {
    let mdps = [
        TabularMdp::tree(6, 1).unwrap(),
        TabularMdp::tree(6, 2).unwrap(),
        TabularMdp::random(6, 3, 5, 4).unwrap(),
    ];
    for mdp in &mdps {
        for step in [CpiStep::Harmonic, CpiStep::Fixed(0.5), CpiStep::Fixed(1.0)] {
            let mut l = Cpi::new(mdp, source(Reference::Current, EXACT), step).unwrap();
            let j = costs(mdp, &mut l, 60, 5);
            // The performance-difference lemma: each step's expected advantage is <= 0.
            assert!(
                j.windows(2).all(|w| w[1] <= w[0] + 1e-12),
                "{} {step:?}: {j:?}",
                mdp.name
            );
            assert!(j[60] < j[0] - 1e-3, "{} {step:?}", mdp.name);
        }
    }
}

#[test]
fn boosting_is_the_softmax_of_the_summed_advantages() {
    let mdp = TabularMdp::tree(5, 6).unwrap();
    let opt = optimal(&mdp);
    let eta = 0.7;
    let mut l = Boosting::new(&mdp, source(Reference::Expert, EXACT), eta).unwrap();
    let n = 20;
    costs(&mdp, &mut l, n, 1);
    // The root is visited every iteration: its logits are -eta * n * A*(root).
    let v = opt.v(0, 0);
    for (t, q) in l.logits(0, 0).iter().zip(opt.q_row(0, 0)) {
        assert!((t + eta * n as f64 * (q - v)).abs() < 1e-12);
    }
    for h in 0..mdp.horizon() {
        for s in 0..mdp.states() {
            let t = l.logits(h, s);
            let z: f64 = t.iter().map(|x| x.exp()).sum();
            for (p, x) in l.policy().row(h, s).iter().zip(t) {
                assert!((p - x.exp() / z).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn compatible_fit_is_the_least_squares_natural_gradient() {
    let pi = [0.5, 0.2, 0.3];
    let t = [0.4, -1.0, 2.5];
    let w = compatible_fit(&pi, &t);
    // Brute force: solve (F + 1 1^T) w = g, F = sum_a pi_a psi_a psi_a^T, g = sum_a pi_a t_a psi_a.
    let n = pi.len();
    let psi = |a: usize| -> Vec<f64> { (0..n).map(|b| (a == b) as u8 as f64 - pi[b]).collect() };
    let mut m = vec![vec![1.0; n + 1]; n];
    for row in m.iter_mut() {
        row[n] = 0.0;
    }
    for a in 0..n {
        let p = psi(a);
        for i in 0..n {
            for j in 0..n {
                m[i][j] += pi[a] * p[i] * p[j];
            }
            m[i][n] += pi[a] * t[a] * p[i];
        }
    }
    for c in 0..n {
        let piv = (c..n)
            .max_by(|&x, &y| m[x][c].abs().total_cmp(&m[y][c].abs()))
            .unwrap();
        m.swap(c, piv);
        for i in 0..n {
            if i != c {
                let f = m[i][c] / m[c][c];
                let pivot = m[c].clone();
                m[i].iter_mut().zip(&pivot).for_each(|(x, y)| *x -= f * y);
            }
        }
    }
    for i in 0..n {
        assert!((w[i] - m[i][n] / m[i][i]).abs() < 1e-12, "{w:?}");
    }
    // For one-hot features the fit is the targets up to a constant.
    let d: Vec<f64> = w.iter().zip(&t).map(|(x, y)| x - y).collect();
    assert!(d.iter().all(|x| (x - d[0]).abs() < 1e-12));
    // Inverse-propensity targets of a ~ pi are unbiased for the whole row.
    for b in 0..n {
        let e: f64 = (0..n).map(|a| pi[a] * ipw_targets(&pi, a, t[a])[b]).sum();
        assert!((e - t[b]).abs() < 1e-12);
    }
}

#[test]
fn npg_step_is_theta_minus_eta_times_the_advantage() {
    let mdp = TabularMdp::random(5, 3, 4, 9).unwrap();
    let eta = 0.4;
    let mut l = Npg::new(
        &mdp,
        source(Reference::Current, EXACT),
        eta,
        Fit::AllActions,
    )
    .unwrap();
    let opt = optimal(&mdp);
    let mut o = QOracle::new(&opt, 0.0, 0).unwrap();
    let mut r = rng(2, 0);
    for _ in 0..5 {
        l.episode(&mdp, &mut o, &mut r).unwrap();
    }
    let before = l.policy().clone();
    let logits: Vec<Vec<f64>> = (0..4)
        .flat_map(|h| (0..5).map(move |s| (h, s)))
        .map(|(h, s)| l.logits(h, s).to_vec())
        .collect();
    let values = evaluate(&mdp, &before);
    l.episode(&mdp, &mut o, &mut r).unwrap();
    let mut moved = 0;
    for (i, old) in logits.iter().enumerate() {
        let (h, s) = (i / 5, i % 5);
        let a: Vec<f64> = values
            .q_row(h, s)
            .iter()
            .map(|q| q - values.v(h, s))
            .collect();
        let d: Vec<f64> = l.logits(h, s).iter().zip(old).map(|(x, y)| x - y).collect();
        if d.iter().all(|x| *x == 0.0) {
            continue;
        }
        moved += 1;
        // theta += -eta A up to a per-state constant, so pi' is pi * exp(-eta A), normalised.
        let c = d[0] + eta * a[0];
        assert!(d
            .iter()
            .zip(&a)
            .all(|(x, y)| (x + eta * y - c).abs() < 1e-12));
        let shifted: Vec<f64> = old.iter().zip(&a).map(|(t, y)| t - eta * y).collect();
        let mut want = vec![0.0; 3];
        softmax_into(&shifted, &mut want);
        for (p, w) in l.policy().row(h, s).iter().zip(&want) {
            assert!((p - w).abs() < 1e-12);
        }
    }
    assert_eq!(moved, mdp.horizon());
}

#[test]
fn one_greedy_step_beats_the_weak_expert() {
    for seed in 1..=3 {
        for mdp in [
            TabularMdp::tree(6, seed).unwrap(),
            TabularMdp::random(6, 3, 4, seed).unwrap(),
        ] {
            let opt = optimal(&mdp);
            let mut o = QOracle::new(&opt, 0.0, 0).unwrap();
            for p in [0.3, 0.6, 0.9] {
                let w = weak_improvement(&mdp, &mut o, p, EXACT, &mut rng(seed, 0)).unwrap();
                assert!(w.improved <= w.weak + 1e-12, "{} p {p}: {w:?}", mdp.name);
                assert!(w.improved >= w.optimal - 1e-12);
                assert_eq!(w.rollouts, 0);
                if mdp.name.starts_with("tree") {
                    // The weak expert misses the best leaf sometimes; the step strictly gains.
                    assert!(w.improved < w.weak - 1e-3, "{p}: {w:?}");
                }
            }
        }
        let mdp = TabularMdp::tree(6, seed).unwrap();
        let opt = optimal(&mdp);
        let mut o = QOracle::new(&opt, 0.0, 0).unwrap();
        let m = Estimator::MonteCarlo { rollouts: 64 };
        let w = weak_improvement(&mdp, &mut o, 0.6, m, &mut rng(seed, 0)).unwrap();
        assert!(w.improved < w.weak, "{w:?}");
        assert_eq!(w.rollouts, mdp.horizon() * mdp.states() * 2 * 64);
    }
}

#[test]
fn members_are_deterministic_under_a_seed() {
    let mdp = TabularMdp::tree(5, 4).unwrap();
    for which in 0..5 {
        let run = |seed| costs(&mdp, members(&mdp, MC)[which].as_mut(), 15, seed);
        let a = run(7);
        assert_eq!(a, run(7), "member {which}");
        assert_ne!(a, run(8), "member {which}");
    }
}

#[test]
fn every_member_converges_to_optimal_on_the_tree_with_exact_advantages() {
    for seed in 1..=3 {
        let mdp = TabularMdp::tree(6, seed).unwrap();
        let best = optimal(&mdp).v(0, 0);
        let names = ["aggrevate", "cpi", "boosting", "npg", "npg-ipw"];
        let tol = [1e-30, 4e-2, 1e-6, 1e-6, 1e-2];
        for (i, mut l) in members(&mdp, EXACT).into_iter().enumerate() {
            let j = costs(&mdp, l.as_mut(), 300, seed);
            let gap = |n: usize| j[n] - best;
            assert!(gap(300) < tol[i], "{} seed {seed}: {}", names[i], gap(300));
            assert!(gap(300) >= -1e-12);
            if names[i] == "cpi" {
                // The mixture keeps 1/(N+1) of the uniform start: its gap falls as 1/N, not to 0.
                assert!(gap(300) < gap(30) / 5.0, "{} {}", gap(30), gap(300));
            }
        }
        let opt = optimal(&mdp);
        let o = QOracle::new(&opt, 0.0, 0).unwrap();
        let mut l = Aggrevate::new(&mdp, &o, source(Reference::Expert, EXACT), 0.5, 0.5).unwrap();
        costs(&mdp, &mut l, 10, seed);
        // The classifier itself is pi* on its path after K - 1 iterations.
        assert!(evaluate(&mdp, l.learned()).v(0, 0) - best == 0.0);
        let mut l = Cpi::new(&mdp, source(Reference::Current, EXACT), CpiStep::Fixed(1.0)).unwrap();
        // eta = 1 is policy iteration on the visited states: exactly optimal.
        assert_eq!(*costs(&mdp, &mut l, 30, seed).last().unwrap(), best);
    }
}

#[test]
fn bad_settings_are_errors() {
    let mdp = TabularMdp::tree(3, 1).unwrap();
    let opt = optimal(&mdp);
    let o = QOracle::new(&opt, 0.0, 0).unwrap();
    let own = source(Reference::Current, EXACT);
    assert!(AdvantageSource::new(Reference::Weak(1.5), EXACT).is_err());
    assert!(
        AdvantageSource::new(Reference::Expert, Estimator::MonteCarlo { rollouts: 0 }).is_err()
    );
    assert!(Aggrevate::new(&mdp, &o, own, 2.0, 0.5).is_err());
    assert!(Aggrevate::new(&mdp, &o, own, 0.5, -0.1).is_err());
    assert!(Cpi::new(&mdp, own, CpiStep::Fixed(0.0)).is_err());
    assert!(Boosting::new(&mdp, own, f64::NAN).is_err());
    assert!(Npg::new(&mdp, own, 0.0, Fit::AllActions).is_err());
    let ok = ApiConfig {
        mdp: "tree".into(),
        depth: 3,
        iterations: 2,
        seeds: vec![1],
        estimator: "exact".into(),
        rollouts: 2,
        weak_p: 0.6,
        beta0: 0.5,
        beta_decay: 0.5,
        eta: 1.0,
        cpi_eta: None,
    };
    assert!(family::run(&ok).is_ok());
    for (bad, says) in [
        (
            ApiConfig {
                depth: 0,
                ..ok.clone()
            },
            "depth 0",
        ),
        (
            ApiConfig {
                iterations: 0,
                ..ok.clone()
            },
            "0 iterations",
        ),
        (
            ApiConfig {
                mdp: "grid".into(),
                ..ok.clone()
            },
            "grid",
        ),
        (
            ApiConfig {
                estimator: "td".into(),
                ..ok.clone()
            },
            "td",
        ),
        (
            ApiConfig {
                seeds: vec![],
                ..ok.clone()
            },
            "seed",
        ),
        (
            ApiConfig {
                weak_p: -1.0,
                ..ok.clone()
            },
            "p -1",
        ),
        (
            ApiConfig {
                cpi_eta: Some(2.0),
                ..ok.clone()
            },
            "step 2",
        ),
    ] {
        let err = family::run(&bad).unwrap_err().to_string();
        assert!(err.contains(says), "{err}");
    }
}
