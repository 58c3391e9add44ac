//! Natural-gradient solves: CG and Woodbury against dense solves, the exact inverse as
//! lambda -> 0, invariance to a scaled layer, and the KL step size.

mod nn_common;

use aggrevated::nn::natural::{cholesky_solve, kl_step_size};
use aggrevated::nn::*;
use ndarray::Array2;
use nn_common::*;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

fn random(k: usize, d: usize, seed: u64) -> (Array2<f64>, Vec<f64>) {
    let mut r = StdRng::seed_from_u64(seed);
    let s = Array2::from_shape_fn((k, d), |_| r.random_range(-1.0..1.0));
    let g = (0..d).map(|_| r.random_range(-1.0..1.0)).collect();
    (s, g)
}

fn dense(s: &Array2<f64>, scale: f64, lambda: f64, g: &[f64]) -> Vec<f64> {
    let d = s.ncols();
    let mut a = s.t().dot(s) * (scale * scale);
    for i in 0..d {
        a[[i, i]] += lambda;
    }
    cholesky_solve(&a, g).unwrap()
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let n: f64 = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
        / n
}

#[test]
fn cg_and_woodbury_agree_with_dense_solve() {
    for (k, d, lambda) in [(5, 12, 0.1), (12, 5, 0.01), (8, 8, 1.0)] {
        let (s, g) = random(k, d, (k * d) as u64);
        let f = Fisher::new(s.view(), 0.7).unwrap();
        let want = dense(&s, 0.7, lambda, &g);
        let w = woodbury(&f, lambda, &g).unwrap();
        assert!(
            rel(&w, &want) < 1e-10,
            "woodbury K={k} d={d}: {}",
            rel(&w, &want)
        );
        // CG in exact arithmetic converges in at most d iterations; 2d absorbs rounding.
        let cg = conjugate_gradient(&f, lambda, &g, 2 * d).unwrap();
        assert!(
            rel(&cg.x, &want) < 1e-8,
            "cg K={k} d={d}: {}",
            rel(&cg.x, &want)
        );
        // A few iterations are a worse solution: the test would notice a CG that does nothing.
        let cg1 = conjugate_gradient(&f, lambda, &g, 1).unwrap();
        assert!(rel(&cg1.x, &want) > 1e-3);
    }
}

#[test]
fn small_lambda_and_enough_scores_give_the_exact_inverse() {
    let (k, d) = (40, 8);
    let (s, g) = random(k, d, 99);
    let scale = Fisher::<f64>::paper_scale(3, k);
    let f = Fisher::new(s.view(), scale).unwrap();
    let exact = dense(&s, scale, 0.0, &g);
    let w = woodbury(&f, 1e-10, &g).unwrap();
    let cg = conjugate_gradient(&f, 1e-10, &g, 3 * d).unwrap();
    assert!(rel(&w, &exact) < 1e-6, "woodbury {}", rel(&w, &exact));
    assert!(rel(&cg.x, &exact) < 1e-6, "cg {}", rel(&cg.x, &exact));
}

const K: usize = 200;
const LAM: f64 = 1e-10;

/// Gaussian MLP scores and Eq. 8 gradient for `obs_scale * x` inputs.
fn grads(pol: &MlpPolicy, p: &[f64], obs_scale: f64, seed: u64) -> (Vec<f64>, Array2<f64>) {
    let mut eps = episodes(seed, 2, &vec![2; K], None, None);
    for e in &mut eps {
        e.obs *= obs_scale;
    }
    let batch = EpisodeBatch::new(&eps).unwrap();
    let mut r = StdRng::seed_from_u64(seed + 1);
    let acts = Actions::Continuous(ndarray::Array3::from_shape_fn((2, K, 1), |_| {
        r.random_range(-1.0..1.0)
    }));
    let adv = Array2::from_shape_fn((2, K), |_| r.random_range(-1.0..1.0));
    let g = pol
        .gradients(
            p,
            &batch,
            &Objective::LogProbAdvantage {
                actions: &acts,
                advantages: &adv,
            },
            Some(&acts),
        )
        .unwrap();
    (g.grad, g.scores.unwrap())
}

#[test]
fn natural_step_is_invariant_to_a_scaled_layer_and_the_plain_gradient_is_not() {
    // Network B reads c*x with first-layer weights W/c: the same function of x, another
    // parametrisation (W_A = c W_B). B's steps mapped to A's coordinates (first layer times c)
    // must equal A's natural step; the plain gradient maps to c^2 times A's on that layer.
    let pol = mlp(2, &[3], Activation::Tanh, gaussian(1, -0.2));
    let c = 5.0;
    // Output weights of order 1 (not the small initial ones) and first-layer weights of order 2
    // (tanh units out of their common linear regime) keep the Fisher well conditioned.
    let mut pa = Policy::<f64>::init_params(&pol, 1);
    pa[pol.layout().block("mlp.1.w").unwrap().offset..][..3].copy_from_slice(&[1.2, -0.9, 0.7]);
    pol.layout()
        .block("mlp.0.w")
        .unwrap()
        .slice_mut(&mut pa)
        .copy_from_slice(&[2.0, -1.5, 0.5, 1.0, 2.5, -2.0]);
    pol.layout()
        .block("mlp.0.b")
        .unwrap()
        .slice_mut(&mut pa)
        .copy_from_slice(&[0.3, -0.6, 1.0]);
    let w = pol.layout().block("mlp.0.w").unwrap().clone();
    let mut pb = pa.clone();
    w.slice_mut(&mut pb).iter_mut().for_each(|v| *v /= c);
    let (ga, sa) = grads(&pol, &pa, 1.0, 3);
    let (gb, sb) = grads(&pol, &pb, c, 3);
    let d = pa.len();
    assert!(sa.nrows() >= d);
    let ng = NaturalConfig {
        lambda: LAM,
        max_kl: 0.01,
        solver: Solver::Woodbury,
        line_search: 0,
        expand: false,
        damping: Default::default(),
    }
    .build()
    .unwrap();
    let sc = Fisher::<f64>::paper_scale(2, K);
    let na = ng.step(&Fisher::new(sa.view(), sc).unwrap(), &ga).unwrap();
    let nb = ng.step(&Fisher::new(sb.view(), sc).unwrap(), &gb).unwrap();
    let to_a = |v: &[f64]| -> Vec<f64> {
        let mut out = v.to_vec();
        w.slice_mut(&mut out).iter_mut().for_each(|x| *x *= c);
        out
    };
    let nat_b_in_a = to_a(&nb.direction);
    // Reference: the undamped dense solve is invariant to rounding (scores and gradient
    // transform exactly by the chain rule).
    let da = dense(&sa, sc, 0.0, &ga);
    assert!(rel(&to_a(&dense(&sb, sc, 0.0, &gb)), &da) < 1e-8);
    // The solvers' damping moves each solution from the undamped one by O(lambda / sigma_min)
    // (measured ~1e-6 here, differently in the two parametrisations), hence 1e-5.
    assert!(
        rel(&nat_b_in_a, &na.direction) < 1e-5,
        "natural: {}",
        rel(&nat_b_in_a, &na.direction)
    );
    assert!((na.eta - nb.eta).abs() < 1e-5 * na.eta);
    let cg = |s: &Array2<f64>, g: &[f64]| {
        conjugate_gradient(&Fisher::new(s.view(), sc).unwrap(), LAM, g, 10 * d)
            .unwrap()
            .x
    };
    let (ca, cb) = (cg(&sa, &ga), to_a(&cg(&sb, &gb)));
    assert!(rel(&cb, &ca) < 1e-5, "natural (CG): {}", rel(&cb, &ca));
    let plain_b_in_a = to_a(&gb);
    assert!(
        rel(&plain_b_in_a, &ga) > 0.5,
        "plain gradient unexpectedly invariant"
    );
}

#[test]
fn kl_step_size_and_measured_kl() {
    // One-step episodes from a linear Gaussian policy: its empirical Fisher with scale
    // 1/sqrt(K) estimates the per-step Fisher, so the KL actually taken (mean per step) must be
    // close to the predicted 0.5 eta^2 x^T I x for a small delta.
    let pol = mlp(2, &[], Activation::Tanh, gaussian(1, 0.0));
    let k = 4000;
    let batch = EpisodeBatch::new(&episodes(5, 2, &vec![1; k], None, None)).unwrap();
    let p = Policy::<f64>::init_params(&pol, 2);
    let tr = pol.forward(&p, &batch).unwrap();
    let mut rng = StdRng::seed_from_u64(6);
    let acts: Vec<Vec<Action<f64>>> = (0..k)
        .map(|b| vec![tr.dist.sample(0, b, &mut rng)])
        .collect();
    let acts = Actions::from_episodes(&acts, 1).unwrap();
    let adv = Array2::from_shape_fn((1, k), |(_, b)| batch.obs[[0, b, 0]]);
    let g = pol
        .gradients(
            &p,
            &batch,
            &Objective::LogProbAdvantage {
                actions: &acts,
                advantages: &adv,
            },
            Some(&acts),
        )
        .unwrap();
    let scores = g.scores.unwrap();
    let f = Fisher::new(scores.view(), 1.0 / (k as f64).sqrt()).unwrap();
    let delta = 1e-3;
    let ng = NaturalConfig {
        lambda: 1e-8,
        max_kl: delta,
        solver: Solver::Cg { iters: 20 },
        line_search: 0,
        expand: false,
        damping: Default::default(),
    }
    .build()
    .unwrap();
    let step = ng.step(&f, &g.grad).unwrap();
    let gx: f64 = g.grad.iter().zip(&step.direction).map(|(a, b)| a * b).sum();
    assert!((step.eta - (delta / gx).sqrt()).abs() < 1e-12);
    let (eta2, pk) = kl_step_size(&f, &g.grad, &step.direction, delta).unwrap();
    assert_eq!((eta2, pk), (step.eta, step.predicted_kl));
    let mut q = p.clone();
    step.apply(&mut q);
    let measured = pol.kl(&p, &q, &batch).unwrap();
    assert!(
        (measured - step.predicted_kl).abs() < 0.15 * step.predicted_kl,
        "measured {measured} predicted {}",
        step.predicted_kl
    );
}

#[test]
fn invalid_natural_settings_are_errors() {
    let (s, g) = random(3, 4, 1);
    assert!(Fisher::new(s.view(), 0.0).is_err());
    let f = Fisher::new(s.view(), 1.0).unwrap();
    assert!(woodbury(&f, 0.0, &g).is_err());
    assert!(conjugate_gradient(&f, 0.1, &g[..3], 4).is_err());
    assert!(NaturalConfig {
        lambda: -1.0,
        max_kl: 0.01,
        solver: Solver::Woodbury,
        line_search: 0,
        expand: false,
        damping: Default::default(),
    }
    .build()
    .is_err());
    assert!(NaturalConfig {
        lambda: 0.1,
        max_kl: 0.0,
        solver: Solver::Woodbury,
        line_search: 0,
        expand: false,
        damping: Default::default(),
    }
    .build()
    .is_err());
    assert!(NaturalConfig {
        lambda: 0.1,
        max_kl: 0.01,
        solver: Solver::Cg { iters: 0 },
        line_search: 0,
        expand: false,
        damping: Default::default(),
    }
    .build()
    .is_err());
    let ng = NaturalConfig {
        lambda: 0.1,
        max_kl: 0.01,
        solver: Solver::Woodbury,
        line_search: 0,
        expand: false,
        damping: Default::default(),
    }
    .build()
    .unwrap();
    assert!(ng.step(&f, &[0.0; 4]).is_err(), "zero gradient has no step");
}

#[test]
fn parallel_solves_are_bit_identical_across_thread_counts() {
    // d spans several of the fixed column chunks, so the chunked products are exercised.
    let (k, d) = (7, 40_000);
    let mut r = StdRng::seed_from_u64(5);
    let s = Array2::from_shape_fn((k, d), |_| r.random_range(-1.0f32..1.0));
    let g: Vec<f32> = (0..d).map(|_| r.random_range(-1.0f32..1.0)).collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let f = Fisher::new(s.view(), 0.3).unwrap();
            let w = woodbury(&f, 0.1, &g).unwrap();
            let c = conjugate_gradient(&f, 0.1, &g, 5).unwrap().x;
            (w, c)
        })
    };
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let (a, b) = (run(1), run(3));
    assert_eq!(bits(&a.0), bits(&b.0));
    assert_eq!(bits(&a.1), bits(&b.1));
}

#[test]
fn gram_space_cg_has_the_iterates_of_plain_cg() {
    for (k, d, lambda) in [(5, 30, 0.05), (20, 6, 0.01), (8, 8, 1.0)] {
        let (s, g) = random(k, d, (7 * k + d) as u64);
        let f = Fisher::new(s.view(), 0.4).unwrap();
        // Up to convergence (at most min(d, K + 1) iterations); beyond, both iterate on noise.
        for iters in [1, 2, 4, 8].into_iter().filter(|&i| i <= d.min(k + 1)) {
            let a = conjugate_gradient(&f, lambda, &g, iters).unwrap();
            let b = conjugate_gradient_gram(&f, lambda, &g, iters).unwrap();
            assert_eq!(a.iterations, b.iterations);
            assert!(
                rel(&b.x, &a.x) < 1e-9,
                "K={k} d={d} iters={iters}: {}",
                rel(&b.x, &a.x)
            );
            assert!((a.residual_norm - b.residual_norm).abs() < 1e-6 * (1.0 + a.residual_norm));
        }
    }
    assert!(NaturalConfig {
        lambda: 0.1,
        max_kl: 0.01,
        solver: Solver::CgGram { iters: 0 },
        line_search: 0,
        expand: false,
        damping: Default::default(),
    }
    .build()
    .is_err());
}

#[test]
fn predicted_kl_from_the_solvers_shortcuts_matches_a_direct_pass() {
    let (s, g) = random(6, 25, 17);
    let f = Fisher::new(s.view(), 0.5).unwrap();
    for solver in [
        Solver::Woodbury,
        Solver::CgGram { iters: 4 },
        Solver::Cg { iters: 4 },
    ] {
        let st = NaturalConfig {
            lambda: 0.05,
            max_kl: 0.02,
            solver,
            line_search: 0,
            expand: false,
            damping: Default::default(),
        }
        .build()
        .unwrap()
        .step(&f, &g)
        .unwrap();
        let (eta, pk) = kl_step_size(&f, &g, &st.direction, 0.02).unwrap();
        assert!((eta - st.eta).abs() < 1e-12 * eta, "{solver:?}");
        assert!(
            (pk - st.predicted_kl).abs() < 1e-10 * pk,
            "{solver:?}: {pk} vs {}",
            st.predicted_kl
        );
        // 0.5 eta^2 x^T I x against the dense Fisher.
        let fd = s.t().dot(&s) * 0.25;
        let x = ndarray::Array1::from(st.direction.clone());
        let want = 0.5 * st.eta * st.eta * x.dot(&fd.dot(&x));
        assert!((want - st.predicted_kl).abs() < 1e-10 * want);
    }
}

#[test]
fn non_finite_scores_are_an_error_for_every_solver() {
    let (mut s, g) = random(4, 10, 3);
    s[[2, 7]] = f64::NAN;
    let f = Fisher::new(s.view(), 1.0).unwrap();
    assert!(woodbury(&f, 0.1, &g).is_err());
    assert!(conjugate_gradient(&f, 0.1, &g, 3).is_err());
    assert!(conjugate_gradient_gram(&f, 0.1, &g, 3).is_err());
    s[[2, 7]] = f64::INFINITY;
    let f = Fisher::new(s.view(), 1.0).unwrap();
    assert!(woodbury(&f, 0.1, &g).is_err());
    assert!(conjugate_gradient_gram(&f, 0.1, &g, 3).is_err());
}

#[test]
fn diagonal_damping_solves_the_diagonally_damped_system() {
    let (k, d, lambda, c) = (6, 15, 0.05, 0.7);
    let (mut s, g) = random(k, d, 11);
    // One parameter no score touches: its damping is the floor alone.
    s.column_mut(3).fill(0.0);
    let diag: Vec<f64> = (0..d)
        .map(|j| c * c * s.column(j).iter().map(|v| v * v).sum::<f64>())
        .collect();
    let mean = diag.iter().sum::<f64>() / d as f64;
    let mut a = s.t().dot(&s) * (c * c);
    for j in 0..d {
        a[[j, j]] += lambda * (diag[j] + 1e-3 * mean);
    }
    let want = cholesky_solve(&a, &g).unwrap();
    let f = Fisher::new(s.view(), c).unwrap();
    for solver in [Solver::Woodbury, Solver::Cg { iters: 4 * d }] {
        let ng = NaturalConfig {
            lambda,
            max_kl: 0.01,
            solver,
            line_search: 0,
            expand: false,
            damping: Damping::Diagonal,
        }
        .build()
        .unwrap();
        let step = ng.step(&f, &g).unwrap();
        assert!(
            rel(&step.direction, &want) < 1e-7,
            "{solver:?}: {}",
            rel(&step.direction, &want)
        );
        let gx: f64 = g.iter().zip(&want).map(|(a, b)| a * b).sum();
        assert!((step.eta - (0.01 / gx).sqrt()).abs() < 1e-9 * step.eta);
        // The identity damping is another system: the test would see the option ignored.
        let plain = NaturalConfig {
            damping: Damping::Identity,
            ..ng.config.clone()
        }
        .build()
        .unwrap()
        .step(&f, &g)
        .unwrap();
        assert!(rel(&plain.direction, &want) > 1e-2);
    }
}

/// `step_overwriting` takes the step `step` takes, bit for bit, and leaves the scores as
/// `S D^{-1/2}` under the diagonal damping (unchanged under the identity).
#[test]
fn overwriting_step_is_the_copying_step() {
    let (k, d, c) = (5, 3 * 4096 + 17, 0.3);
    let (s, g) = random(k, d, 23);
    for damping in [Damping::Diagonal, Damping::Identity] {
        for solver in [Solver::Woodbury, Solver::Cg { iters: 8 }] {
            let ng = NaturalConfig {
                lambda: 0.5,
                max_kl: 0.01,
                solver,
                line_search: 0,
                expand: false,
                damping,
            }
            .build()
            .unwrap();
            let want = ng.step(&Fisher::new(s.view(), c).unwrap(), &g).unwrap();
            let mut own = s.clone();
            let got = ng.step_overwriting(own.view_mut(), c, &g).unwrap();
            assert_eq!(got.direction, want.direction, "{damping:?} {solver:?}");
            assert_eq!((got.eta, got.predicted_kl), (want.eta, want.predicted_kl));
            assert_eq!(own == s, damping == Damping::Identity, "{damping:?}");
        }
    }
}

/// A small MLP policy, a batch of 40 episodes, its parameters and its Eq. 7 gradient: the
/// line-search tests' setting.
fn line_search_case() -> (MlpPolicy, EpisodeBatch<f64>, Vec<f64>, Gradients<f64>) {
    let pol = mlp(2, &[4], Activation::Tanh, categorical(3));
    let k = 40;
    let batch = EpisodeBatch::new(&episodes(7, 2, &vec![3; k], None, None)).unwrap();
    let p = Policy::<f64>::init_params(&pol, 3);
    let adv = ndarray::Array3::from_shape_fn((3, k, 3), |(t, b, a)| {
        batch.obs[[t, b, 0]] * (a as f64 - 1.0)
    });
    let g = pol
        .gradients(&p, &batch, &Objective::ExpectedAdvantage(&adv), None)
        .unwrap();
    (pol, batch, p, g)
}

#[test]
fn line_search_keeps_the_measured_kl_within_the_bound() {
    let (pol, batch, p, g) = line_search_case();
    let k = batch.lengths.len();
    // A deliberately loose KL bound for the step size, a tight one for the line search.
    let (s, _) = random(k, p.len(), 5);
    let f = Fisher::new(s.view(), 1.0 / (k as f64).sqrt()).unwrap();
    let ng = NaturalConfig {
        lambda: 0.1,
        max_kl: 50.0,
        solver: Solver::Woodbury,
        line_search: 0,
        expand: false,
        damping: Damping::Identity,
    }
    .build()
    .unwrap();
    let big = ng.step(&f, &g.grad).unwrap();
    let mut q = p.clone();
    big.apply(&mut q);
    let unchecked = pol.kl(&p, &q, &batch).unwrap();
    let bound = 1e-3;
    assert!(
        unchecked > 10.0 * bound,
        "the full step must break the bound"
    );

    let before = pol.forward(&p, &batch).unwrap();
    let mut none = big.clone();
    let mut params = p.clone();
    assert!(none
        .apply_within(&pol, &mut params, &batch, &before, bound, 0, false)
        .is_err());
    assert_eq!(params, p, "a failed line search leaves the parameters");

    let mut step = big.clone();
    let kl = step
        .apply_within(&pol, &mut params, &batch, &before, bound, 30, false)
        .unwrap();
    assert!(kl <= bound && kl > 0.0, "measured {kl}");
    assert!((pol.kl(&p, &params, &batch).unwrap() - kl).abs() < 1e-12);
    assert!(step.eta < big.eta / 2.0);
    // Not needlessly short: the retries aim at 0.7 of the bound.
    assert!(kl > 0.01 * bound, "measured {kl}");
}

/// With `expand`, a line search whose accepted step falls far short of its aim takes one longer
/// trial: never past the bound, never shorter than without it, and longer in some of these
/// cases (which the test requires, so that it checks something).
#[test]
fn expanding_line_search_stays_within_the_bound_and_gets_closer_to_it() {
    let (pol, batch, p, g) = line_search_case();
    let k = batch.lengths.len();
    let (s, _) = random(k, p.len(), 5);
    let f = Fisher::new(s.view(), 1.0 / (k as f64).sqrt()).unwrap();
    let before = pol.forward(&p, &batch).unwrap();
    let mut expanded = 0;
    for max_kl in [1.0, 10.0, 50.0, 200.0] {
        let big = NaturalConfig {
            lambda: 0.1,
            max_kl,
            solver: Solver::Woodbury,
            line_search: 0,
            expand: false,
            damping: Damping::Identity,
        }
        .build()
        .unwrap()
        .step(&f, &g.grad)
        .unwrap();
        for bound in [1e-2, 1e-3, 1e-4] {
            let run = |expand| {
                let mut step = big.clone();
                let mut q = p.clone();
                let kl = step
                    .apply_within(&pol, &mut q, &batch, &before, bound, 30, expand)
                    .unwrap();
                assert!((pol.kl(&p, &q, &batch).unwrap() - kl).abs() < 1e-12);
                kl
            };
            let (plain, wide) = (run(false), run(true));
            assert!(wide <= bound, "{wide} > {bound}");
            assert!(wide >= plain, "{wide} < {plain}");
            if wide > plain {
                expanded += 1;
                assert!(
                    plain < 0.35 * bound,
                    "expanded from {plain} (bound {bound})"
                );
            }
        }
    }
    assert!(expanded > 0, "no case expanded");
}
