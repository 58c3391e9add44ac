//! Exact gradients against central finite differences, in f64. With h = 1e-5 the truncation
//! error of a central difference is O(h^2 f''') ~ 1e-10 and the rounding error
//! O(eps |f| / h) ~ 1e-11, so a correct gradient agrees to ~1e-7 relative; a wrong term shows
//! up at 1e-2 or worse. The threshold 1e-6 sits between the two (entries below 1e-3 are held
//! to 1e-9 absolute instead, see `nn_common::FLOOR`).

mod nn_common;

use aggrevated::nn::*;
use ndarray::{Array2, Array3};
use nn_common::*;

const TOL: f64 = 1e-6;

fn expected_adv_check(
    policy: &dyn Policy<f64>,
    batch: &EpisodeBatch<f64>,
    actions: usize,
    seed: u64,
) {
    expected_adv_check_at(policy, batch, actions, seed, policy.init_params(seed))
}

/// The initial parameters plus uniform noise: away from blocks that start at zero.
fn perturbed(policy: &dyn Policy<f64>, seed: u64) -> Vec<f64> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut p = policy.init_params(seed);
    p.iter_mut().for_each(|v| *v += rng.random_range(-0.5..0.5));
    p
}

fn expected_adv_check_at(
    policy: &dyn Policy<f64>,
    batch: &EpisodeBatch<f64>,
    actions: usize,
    seed: u64,
    p: Vec<f64>,
) {
    let adv = advantages3(seed + 1, batch, actions);
    let g = policy
        .gradients(&p, batch, &Objective::ExpectedAdvantage(&adv), None)
        .unwrap();
    let mut loss = |q: &[f64]| {
        let t = policy.forward(q, batch).unwrap();
        t.dist.expected_advantage(&adv, &t.lengths).unwrap().0
    };
    let err = check_all(&mut loss, &p, &g.grad, 1e-5);
    assert!(err < TOL, "Eq. 7 gradient relative error {err}");
}

fn log_prob_adv_check(policy: &dyn Policy<f64>, batch: &EpisodeBatch<f64>, seed: u64) {
    log_prob_adv_check_at(policy, batch, seed, policy.init_params(seed))
}

fn log_prob_adv_check_at(
    policy: &dyn Policy<f64>,
    batch: &EpisodeBatch<f64>,
    seed: u64,
    p: Vec<f64>,
) {
    let t0 = policy.forward(&p, batch).unwrap();
    let acts = Actions::from_episodes(
        &sample_actions(seed + 2, &t0.dist, &batch.lengths),
        batch.steps(),
    )
    .unwrap();
    let adv = Array2::from_shape_fn((batch.steps(), batch.episodes()), |(t, b)| {
        ((t * 7 + b * 3) % 5) as f64 - 2.0
    });
    let obj = Objective::LogProbAdvantage {
        actions: &acts,
        advantages: &adv,
    };
    let g = policy.gradients(&p, batch, &obj, Some(&acts)).unwrap();
    let mut loss = |q: &[f64]| {
        let t = policy.forward(q, batch).unwrap();
        t.dist
            .log_prob_advantage(&acts, &adv, &t.lengths)
            .unwrap()
            .0
    };
    let err = check_all(&mut loss, &p, &g.grad, 1e-5);
    assert!(err < TOL, "Eq. 8/9 gradient relative error {err}");

    // Score vectors: row i is the gradient of log rho(tau_i) alone.
    let s = g.scores.unwrap();
    assert_eq!(s.dim(), (batch.episodes(), policy.num_params()));
    for i in 0..batch.episodes() {
        let mut lrho = |q: &[f64]| {
            let t = policy.forward(q, batch).unwrap();
            let lp = t.dist.log_prob(&acts, &t.lengths).unwrap();
            (0..t.lengths[i]).map(|s| lp[[s, i]]).sum::<f64>()
        };
        let err = check_all(&mut lrho, &p, s.row(i).as_slice().unwrap(), 1e-5);
        assert!(err < TOL, "score vector {i} relative error {err}");
    }
}

#[test]
fn mlp_tanh_masked_softmax_eq7() {
    let pol = mlp(4, &[5, 3], Activation::Tanh, categorical(4));
    let batch = EpisodeBatch::new(&episodes(1, 4, &[3, 1, 2], None, Some(4))).unwrap();
    expected_adv_check(&pol, &batch, 4, 10);
    log_prob_adv_check(&pol, &batch, 11);
}

#[test]
fn mlp_relu_categorical_and_gaussian() {
    // h = 1e-5 crosses a ReLU kink only if a pre-activation lies within 1e-5 of 0.
    let pol = mlp(3, &[6], Activation::Relu, categorical(3));
    let batch = EpisodeBatch::new(&episodes(2, 3, &[2, 4], None, None)).unwrap();
    expected_adv_check(&pol, &batch, 3, 20);
    let gpol = mlp(3, &[4], Activation::Relu, gaussian(2, -0.3));
    log_prob_adv_check(&gpol, &batch, 21);
}

#[test]
fn lstm_over_sequence_gaussian_and_categorical() {
    let gpol = lstm(3, 4, gaussian(2, 0.2));
    let batch = EpisodeBatch::new(&episodes(3, 3, &[5, 2, 4], None, None)).unwrap();
    log_prob_adv_check(&gpol, &batch, 30);
    let cpol = lstm(3, 4, categorical(3));
    let mbatch = EpisodeBatch::new(&episodes(4, 3, &[5, 2, 4], None, Some(3))).unwrap();
    expected_adv_check(&cpol, &mbatch, 3, 31);
    log_prob_adv_check(&cpol, &mbatch, 32);
}

#[test]
fn gru_over_sequence_gaussian_and_categorical() {
    let gpol = gru(3, 4, gaussian(2, 0.2));
    let batch = EpisodeBatch::new(&episodes(3, 3, &[5, 2, 4], None, None)).unwrap();
    log_prob_adv_check(&gpol, &batch, 33);
    let cpol = gru(3, 4, categorical(3));
    let mbatch = EpisodeBatch::new(&episodes(4, 3, &[5, 2, 4], None, Some(3))).unwrap();
    expected_adv_check(&cpol, &mbatch, 3, 34);
    log_prob_adv_check(&cpol, &mbatch, 35);
}

#[test]
fn seq2seq_eq7_eq8_and_scores() {
    let pol = seq2seq(3, 2, 4, categorical(4));
    // Encoder and decoder lengths both vary, so masking of both is exercised.
    let batch =
        EpisodeBatch::new(&episodes(5, 2, &[4, 6, 2], Some((3, &[3, 1, 4])), Some(4))).unwrap();
    expected_adv_check(&pol, &batch, 4, 40);
    log_prob_adv_check(&pol, &batch, 41);
}

#[test]
fn pointer_seq2seq_eq7_eq8_and_scores() {
    // Two of the four observation values point into the input; both encoders and the
    // scatter of the memory's gradient are checked, with varying lengths of both sequences.
    let pol = pointer_seq2seq(3, 4, 3, 2, categorical(4));
    let eps = pointer_episodes(6, 4, &[4, 6, 2], (3, &[3, 1, 4]), Some(4), 2);
    let batch = EpisodeBatch::new(&eps).unwrap();
    expected_adv_check(&pol, &batch, 4, 42);
    log_prob_adv_check(&pol, &batch, 43);
}

#[test]
fn attention_seq2seq_eq7_eq8_and_scores() {
    // Attention over the forward encoder's states, and over both encoders' with pointers:
    // queries, softmax weights, contexts and the memory's gradient, with varying lengths.
    // At the initial parameters (zero queries, uniform weights) and at perturbed ones.
    let pol = attention_seq2seq(3, 2, 4, 0, true, categorical(4));
    let batch =
        EpisodeBatch::new(&episodes(7, 2, &[4, 6, 2], Some((3, &[3, 1, 4])), Some(4))).unwrap();
    expected_adv_check(&pol, &batch, 4, 44);
    log_prob_adv_check(&pol, &batch, 45);
    expected_adv_check_at(&pol, &batch, 4, 44, perturbed(&pol, 1));
    log_prob_adv_check_at(&pol, &batch, 45, perturbed(&pol, 2));
    let pol = attention_seq2seq(3, 4, 3, 2, true, categorical(4));
    let eps = pointer_episodes(8, 4, &[4, 6, 2], (3, &[3, 1, 4]), Some(4), 2);
    let batch = EpisodeBatch::new(&eps).unwrap();
    expected_adv_check(&pol, &batch, 4, 46);
    log_prob_adv_check(&pol, &batch, 47);
    expected_adv_check_at(&pol, &batch, 4, 46, perturbed(&pol, 3));
    log_prob_adv_check_at(&pol, &batch, 47, perturbed(&pol, 4));
}

#[test]
fn embedding_seq2seq_eq7_eq8_and_scores() {
    // Two id columns (tables of 5 x 2 and 3 x 3) before two dense values: the tables' row
    // gradients from the forward encoder's input gradient, and with pointers also from the
    // backward encoder's (un-reversed), summed (Eq. 7, Eq. 8/9) and per episode (scores);
    // with and without attention, at the initial parameters and at perturbed ones.
    let tables = [(5, 2), (3, 3)];
    for (seed, pointers, attention) in
        [(50, 0, false), (52, 0, true), (54, 2, false), (56, 2, true)]
    {
        let pol = embedding_seq2seq(4, 4, 3, pointers, attention, categorical(4), &tables);
        let mut eps = pointer_episodes(seed, 4, &[4, 6, 2], (4, &[3, 1, 4]), Some(4), pointers);
        with_ids(seed, &mut eps, &[5, 3]);
        let batch = EpisodeBatch::new(&eps).unwrap();
        expected_adv_check(&pol, &batch, 4, seed);
        log_prob_adv_check(&pol, &batch, seed + 1);
        expected_adv_check_at(&pol, &batch, 4, seed, perturbed(&pol, seed));
        log_prob_adv_check_at(&pol, &batch, seed + 1, perturbed(&pol, seed + 1));
    }
}

#[test]
fn masked_softmax_gives_illegal_actions_zero_probability_and_gradient() {
    let logits: Array3<f64> =
        Array3::from_shape_vec((1, 2, 4), vec![0.3, -1.0, 2.0, 0.5, 1.0, 1.0, 1.0, 1.0]).unwrap();
    let mut legal = Array3::from_elem((1, 2, 4), true);
    legal[[0, 0, 2]] = false;
    legal[[0, 1, 0]] = false;
    legal[[0, 1, 3]] = false;
    let lengths = [1, 1];
    let d = heads::categorical(logits.clone(), Some(&legal), &lengths).unwrap();
    let DistBatch::Categorical { probs, .. } = &d else {
        panic!()
    };
    assert_eq!(probs[[0, 0, 2]], 0.0);
    assert_eq!(probs[[0, 1, 0]], 0.0);
    assert_eq!(probs[[0, 1, 3]], 0.0);
    assert!((probs[[0, 1, 1]] - 0.5).abs() < 1e-15);
    let total: f64 = probs.iter().sum();
    assert!((total - 2.0).abs() < 1e-12);
    let mut adv = Array3::from_shape_vec(
        (1, 2, 4),
        vec![0.5, -0.2, f64::NAN, 1.0, f64::INFINITY, 0.3, -0.4, f64::NAN],
    )
    .unwrap();
    let (_, g) = d.expected_advantage(&adv, &lengths).unwrap();
    for (k, b) in [(2, 0), (0, 1), (3, 1)] {
        assert_eq!(g.d_out[[0, b, k]], 0.0, "illegal action got gradient");
    }
    // Gradient w.r.t. the logits against finite differences.
    let flat: Vec<f64> = logits.iter().copied().collect();
    let an: Vec<f64> = g.d_out.iter().copied().collect();
    let mut f = |q: &[f64]| {
        let l = Array3::from_shape_vec((1, 2, 4), q.to_vec()).unwrap();
        heads::categorical(l, Some(&legal), &lengths)
            .unwrap()
            .expected_advantage(&adv, &lengths)
            .unwrap()
            .0
    };
    let err = check_all(&mut f, &flat, &an, 1e-5);
    assert!(err < TOL, "masked softmax gradient error {err}");
    // A legal action with a non-finite advantage is an error, not a NaN.
    adv[[0, 0, 0]] = f64::NAN;
    assert!(d.expected_advantage(&adv, &lengths).is_err());
}

#[test]
fn gaussian_log_likelihood_gradient() {
    let mean = Array3::from_shape_vec((2, 1, 2), vec![0.1, -0.4, 0.7, 0.2]).unwrap();
    let ls = ndarray::arr1(&[-0.5, 0.3]);
    let acts =
        Actions::Continuous(Array3::from_shape_vec((2, 1, 2), vec![0.5, -1.0, 0.0, 0.9]).unwrap());
    let adv = ndarray::arr2(&[[1.5], [-0.5]]);
    let lengths = [2];
    let d = DistBatch::Gaussian {
        mean: mean.clone(),
        log_std: ls.clone(),
    };
    let (v, g) = d.log_prob_advantage(&acts, &adv, &lengths).unwrap();
    // Closed form at one point: log N(0.5; 0.1, e^-0.5) + log N(-1; -0.4, e^0.3).
    let lp = |a: f64, m: f64, s: f64| {
        -0.5 * ((a - m) / s.exp()).powi(2) - s - 0.5 * (2.0 * std::f64::consts::PI).ln()
    };
    let want = 1.5 * (lp(0.5, 0.1, -0.5) + lp(-1.0, -0.4, 0.3))
        - 0.5 * (lp(0.0, 0.7, -0.5) + lp(0.9, 0.2, 0.3));
    assert!((v - want).abs() < 1e-12);
    // Means then log-stds (log-std gradient summed over steps) vs finite differences.
    let mut x: Vec<f64> = mean.iter().copied().collect();
    x.extend(ls.iter());
    let dls = g.d_log_std.unwrap();
    let mut an: Vec<f64> = g.d_out.iter().copied().collect();
    an.push(dls[[0, 0, 0]] + dls[[1, 0, 0]]);
    an.push(dls[[0, 0, 1]] + dls[[1, 0, 1]]);
    let mut f = |q: &[f64]| {
        let d = DistBatch::Gaussian {
            mean: Array3::from_shape_vec((2, 1, 2), q[..4].to_vec()).unwrap(),
            log_std: ndarray::arr1(&q[4..]),
        };
        d.log_prob_advantage(&acts, &adv, &lengths).unwrap().0
    };
    let err = check_all(&mut f, &x, &an, 1e-5);
    assert!(err < TOL, "Gaussian gradient error {err}");
}

#[test]
fn summed_gradient_is_sum_of_per_episode_rows() {
    let pol = seq2seq(3, 2, 5, categorical(3));
    let batch = EpisodeBatch::new(&episodes(
        6,
        2,
        &[4, 6, 2, 5],
        Some((3, &[3, 1, 4, 2])),
        Some(3),
    ))
    .unwrap();
    let p = Policy::<f64>::init_params(&pol, 3);
    let tr = pol.forward(&p, &batch).unwrap();
    let adv = advantages3(7, &batch, 3);
    let (_, g) = tr.dist.expected_advantage(&adv, &tr.lengths).unwrap();
    let out = pol
        .backward(
            &p,
            &batch,
            &tr,
            &[
                Channel {
                    grad: &g,
                    reduce: Reduce::Sum,
                },
                Channel {
                    grad: &g,
                    reduce: Reduce::PerEpisode,
                },
            ],
        )
        .unwrap();
    let sum = out[0].clone().into_sum().unwrap();
    let rows = out[1].clone().into_rows().unwrap();
    let rs = rows.sum_axis(ndarray::Axis(0));
    for (a, b) in sum.iter().zip(rs.iter()) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + a.abs()), "{a} vs {b}");
    }
}

#[test]
fn episode_gradient_does_not_depend_on_padding_or_batch_mates() {
    let pol = seq2seq(3, 2, 4, categorical(3));
    let eps = episodes(8, 2, &[2, 6], Some((3, &[2, 5])), Some(3));
    let both = EpisodeBatch::new(&eps).unwrap();
    let alone = EpisodeBatch::new(&eps[..1]).unwrap();
    let p = Policy::<f64>::init_params(&pol, 4);
    let tb = pol.forward(&p, &both).unwrap();
    let ta = pol.forward(&p, &alone).unwrap();
    let acts_b =
        Actions::from_episodes(&sample_actions(9, &tb.dist, &both.lengths), both.steps()).unwrap();
    let Actions::Discrete(ab) = &acts_b else {
        panic!()
    };
    let acts_a = Actions::Discrete(ab.slice(ndarray::s![..2, ..1]).to_owned());
    let (_, gb) = tb.dist.score(&acts_b, &tb.lengths).unwrap();
    let (_, ga) = ta.dist.score(&acts_a, &ta.lengths).unwrap();
    let sb = pol
        .backward(
            &p,
            &both,
            &tb,
            &[Channel {
                grad: &gb,
                reduce: Reduce::PerEpisode,
            }],
        )
        .unwrap();
    let sa = pol
        .backward(
            &p,
            &alone,
            &ta,
            &[Channel {
                grad: &ga,
                reduce: Reduce::PerEpisode,
            }],
        )
        .unwrap();
    let rb = sb[0].clone().into_rows().unwrap();
    let ra = sa[0].clone().into_rows().unwrap();
    for (a, b) in rb.row(0).iter().zip(ra.row(0).iter()) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + a.abs()));
    }
}

#[test]
fn entropy_gradient_through_the_policy() {
    let pol = lstm(3, 4, categorical(4));
    let batch = EpisodeBatch::new(&episodes(12, 3, &[3, 2], None, Some(4))).unwrap();
    // Larger output weights than at init, so the entropy is far from its maximum.
    let mut p = Policy::<f64>::init_params(&pol, 5);
    pol.layout()
        .block("out.w")
        .unwrap()
        .slice_mut(&mut p)
        .iter_mut()
        .for_each(|v| *v *= 20.0);
    let tr = pol.forward(&p, &batch).unwrap();
    let (h, g) = tr.dist.entropy_grad(&tr.lengths);
    assert_eq!(h, tr.dist.entropy(&tr.lengths));
    let grad = pol
        .backward(
            &p,
            &batch,
            &tr,
            &[Channel {
                grad: &g,
                reduce: Reduce::Sum,
            }],
        )
        .unwrap();
    let grad = grad[0].clone().into_sum().unwrap();
    let mut f = |q: &[f64]| pol.entropy(q, &batch).unwrap();
    let err = check_all(&mut f, &p, &grad, 1e-5);
    assert!(err < TOL, "entropy gradient relative error {err}");

    let gp = mlp(3, &[2], Activation::Tanh, gaussian(2, 0.4));
    let b2 = EpisodeBatch::new(&episodes(13, 3, &[3, 2], None, None)).unwrap();
    let p = Policy::<f64>::init_params(&gp, 1);
    let tr = gp.forward(&p, &b2).unwrap();
    let (_, g) = tr.dist.entropy_grad(&tr.lengths);
    let grad = gp
        .backward(
            &p,
            &b2,
            &tr,
            &[Channel {
                grad: &g,
                reduce: Reduce::Sum,
            }],
        )
        .unwrap();
    let grad = grad[0].clone().into_sum().unwrap();
    let mut f = |q: &[f64]| gp.entropy(q, &b2).unwrap();
    let err = check_all(&mut f, &p, &grad, 1e-5);
    assert!(err < TOL, "Gaussian entropy gradient relative error {err}");
}

/// The conv net's cross-entropy gradient (conv, ReLU, max pool, side inputs, dense layers)
/// against central differences, at every parameter of a small net and random inputs. Pixels
/// are spread so that no max-pool tie or ReLU kink sits within the step.
#[test]
fn conv_net_cross_entropy() {
    use aggrevated::nn::convnet::ConvNetConfig;
    let cfg = ConvNetConfig {
        size: 8,
        channels: vec![3, 4],
        kernel: 3,
        side: 2,
        hidden: vec![6],
        classes: 4,
        sequence: None,
    };
    let g = check_conv_net(&cfg, &[1, 3, 0], 3);
    assert!(
        g.iter().any(|v| v.abs() > 1e-3),
        "a gradient that is all zeros checks nothing"
    );
}

/// The conv net `cfg`'s cross-entropy gradient at `labels` (one random raster and side row
/// each) against central differences at every parameter; returns the gradient.
fn check_conv_net(
    cfg: &aggrevated::nn::convnet::ConvNetConfig,
    labels: &[usize],
    seed: u64,
) -> Vec<f64> {
    use ndarray::Array2;
    use rand::{RngExt, SeedableRng};
    let net = cfg.build().unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let flat: Vec<f64> = net
        .init_params::<f64>(seed + 2)
        .into_iter()
        .map(|v| v + rng.random_range(-0.05..0.05))
        .collect();
    let n = labels.len();
    let px = Array2::from_shape_fn((n, cfg.size * cfg.size), |_| rng.random_range(0.0..1.0));
    let side = Array2::from_shape_fn((n, cfg.side), |_| rng.random_range(-1.0..1.0));
    let w = 1.0 / n as f64;
    let (_, g) = net
        .loss_and_gradient(&flat, px.view(), side.view(), labels, w)
        .unwrap();
    let mut f = |p: &[f64]| {
        net.loss_and_gradient(p, px.view(), side.view(), labels, w)
            .unwrap()
            .0
    };
    let err = check_all(&mut f, &flat, &g, 1e-5);
    assert!(err < TOL, "max relative error {err}");
    g
}

/// The same with a 1-D convolutional encoder of a sequence among the side inputs: its
/// kernels' gradients flow from the dense layers through its pooling and ReLUs.
#[test]
fn conv_net_with_a_sequence_encoder() {
    use aggrevated::nn::convnet::{ConvNetConfig, SequenceConfig};
    let cfg = ConvNetConfig {
        size: 4,
        channels: vec![2],
        kernel: 3,
        side: 1 + 8 * 3,
        hidden: vec![5],
        classes: 3,
        sequence: Some(SequenceConfig {
            start: 1,
            steps: 8,
            dims: 3,
            channels: vec![3, 4],
            kernel: 3,
        }),
    };
    let g = check_conv_net(&cfg, &[2, 0, 1], 4);
    let seq = cfg
        .build()
        .unwrap()
        .layout
        .block("seq.0.w")
        .cloned()
        .unwrap();
    assert!(
        seq.slice(&g).iter().any(|v| v.abs() > 1e-4),
        "the first sequence block gets a gradient"
    );
}

/// Policy boosting's fit: least squares of the centred logits, through a masked softmax.
#[test]
fn centered_regression_of_the_logits() {
    let pol = mlp(4, &[5], Activation::Tanh, categorical(4));
    let batch = EpisodeBatch::new(&episodes(3, 4, &[3, 1, 2], None, Some(4))).unwrap();
    let p = perturbed(&pol, 13);
    let y = advantages3(14, &batch, 4);
    let g = pol
        .gradients(&p, &batch, &Objective::CenteredRegression(&y), None)
        .unwrap();
    let mut loss = |q: &[f64]| {
        let t = pol.forward(q, &batch).unwrap();
        t.dist.centered_squared_error(&y, &t.lengths).unwrap().0
    };
    assert!(loss(&p) > 0.0);
    let err = check_all(&mut loss, &p, &g.grad, 1e-5);
    assert!(
        err < TOL,
        "centred regression gradient relative error {err}"
    );
    // Targets equal to the logits plus a constant per state are fitted exactly.
    let t = pol.forward(&p, &batch).unwrap();
    let DistBatch::Categorical { log_probs, .. } = &t.dist else {
        panic!("categorical")
    };
    let shifted = Array3::from_shape_fn(log_probs.dim(), |(s, e, a)| {
        let v = log_probs[[s, e, a]];
        if v.is_finite() {
            v + (s * 3 + e) as f64
        } else {
            0.0
        }
    });
    let (l, d) = t.dist.centered_squared_error(&shifted, &t.lengths).unwrap();
    assert!(l < 1e-20 && d.d_out.iter().all(|v| v.abs() < 1e-10), "{l}");
}
