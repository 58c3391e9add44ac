//! Rollout stepping, determinism, entropy/KL and error handling of the policies.

mod nn_common;

#[allow(unused_imports)]
use aggrevated::nn::HeadGrad;
use aggrevated::nn::*;
use ndarray::{s, Array2, Array3};
use nn_common::*;

fn small_seq2seq() -> Seq2SeqPolicy {
    seq2seq(3, 2, 5, categorical(4))
}

fn probs(d: &DistBatch<f64>) -> &Array3<f64> {
    match d {
        DistBatch::Categorical { probs, .. } => probs,
        _ => panic!("categorical expected"),
    }
}

/// Steps `pol` through `batch` and compares every valid step with the batched forward pass.
fn assert_stepping_matches_forward(pol: &Seq2SeqPolicy, batch: &EpisodeBatch<f64>, seed: u64) {
    let p = Policy::<f64>::init_params(pol, seed);
    let full = pol.forward(&p, batch).unwrap();
    let mut st = pol.start(&p, 3, batch.context.as_ref()).unwrap();
    for t in 0..batch.steps() {
        let obs = batch.obs.slice(s![t, .., ..]);
        // Rows past their episode's end get an all-legal mask; their output is ignored.
        let mut legal = batch
            .legal
            .as_ref()
            .unwrap()
            .slice(s![t, .., ..])
            .to_owned();
        for b in 0..3 {
            if t >= batch.lengths[b] {
                legal.row_mut(b).fill(true);
            }
        }
        let d = pol.step(&p, &mut st, obs, Some(legal.view())).unwrap();
        for b in 0..3 {
            if t < batch.lengths[b] {
                for k in 0..4 {
                    let (a, f) = (probs(&d)[[0, b, k]], probs(&full.dist)[[t, b, k]]);
                    assert!(
                        (a - f).abs() < 1e-12,
                        "step {t} episode {b} action {k}: {a} vs {f}"
                    );
                }
            }
        }
    }
}

#[test]
fn stepping_matches_batched_forward() {
    let batch =
        EpisodeBatch::new(&episodes(1, 2, &[4, 6, 2], Some((3, &[3, 1, 4])), Some(4))).unwrap();
    assert_stepping_matches_forward(&small_seq2seq(), &batch, 5);
    let eps = pointer_episodes(1, 4, &[4, 6, 2], (3, &[3, 1, 4]), Some(4), 2);
    let batch = EpisodeBatch::new(&eps).unwrap();
    assert_stepping_matches_forward(&pointer_seq2seq(3, 4, 5, 2, categorical(4)), &batch, 5);
    let attending = attention_seq2seq(3, 4, 5, 2, true, categorical(4));
    assert_stepping_matches_forward(&attending, &batch, 6);
    let batch =
        EpisodeBatch::new(&episodes(1, 2, &[4, 6, 2], Some((3, &[3, 1, 4])), Some(4))).unwrap();
    let attending = attention_seq2seq(3, 2, 5, 0, true, categorical(4));
    assert_stepping_matches_forward(&attending, &batch, 7);
    // With embedding tables: `start` looks the ids up as `forward` does, for both encoders.
    for (np, att) in [(0, false), (0, true), (2, false), (2, true)] {
        let mut eps = pointer_episodes(2, 4, &[4, 6, 2], (4, &[3, 1, 4]), Some(4), np);
        with_ids(3, &mut eps, &[5, 3]);
        let pol = embedding_seq2seq(4, 4, 5, np, att, categorical(4), &[(5, 2), (3, 3)]);
        assert_stepping_matches_forward(&pol, &EpisodeBatch::new(&eps).unwrap(), 8);
    }

    for lp in [lstm(2, 3, gaussian(2, 0.0)), gru(2, 3, gaussian(2, 0.0))] {
        // Mixed lengths: rows that ended keep their state and must not disturb the others.
        let batch = EpisodeBatch::new(&episodes(2, 2, &[3, 1, 2], None, None)).unwrap();
        let p = Policy::<f64>::init_params(&lp, 6);
        let full = lp.forward(&p, &batch).unwrap();
        let mut st = lp.start(&p, 3, None).unwrap();
        for t in 0..3 {
            let d = lp
                .step(&p, &mut st, batch.obs.slice(s![t, .., ..]), None)
                .unwrap();
            let (DistBatch::Gaussian { mean: m1, .. }, DistBatch::Gaussian { mean: m2, .. }) =
                (&d, &full.dist)
            else {
                panic!()
            };
            for b in 0..3 {
                if t < batch.lengths[b] {
                    for k in 0..2 {
                        let (a, f) = (m1[[0, b, k]], m2[[t, b, k]]);
                        assert!((a - f).abs() < 1e-12, "{:?} step {t} row {b}", lp.cell());
                    }
                }
            }
        }
    }
}

#[test]
fn per_episode_rows_are_bit_identical_across_thread_counts() {
    let pol = seq2seq(20, 10, 16, categorical(4));
    let eps64 = episodes(
        3,
        10,
        &[7, 9, 3, 8, 5, 6],
        Some((20, &[4, 5, 2, 4, 3, 3])),
        Some(4),
    );
    let eps: Vec<Episode<f32>> = eps64
        .iter()
        .map(|e| Episode {
            context: e.context.as_ref().map(|c| c.mapv(|v| v as f32)),
            obs: e.obs.mapv(|v| v as f32),
            legal: e.legal.clone(),
        })
        .collect();
    let batch = EpisodeBatch::new(&eps).unwrap();
    let p: Vec<f32> = pol.init_params(7);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let tr = pol.forward(&p, &batch).unwrap();
            let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(11);
            let acts: Vec<Vec<Action<f32>>> = batch
                .lengths
                .iter()
                .enumerate()
                .map(|(b, &l)| (0..l).map(|t| tr.dist.sample(t, b, &mut rng)).collect())
                .collect();
            let acts = Actions::from_episodes(&acts, batch.steps()).unwrap();
            pol.gradients(
                &p,
                &batch,
                &Objective::LogProbAdvantage {
                    actions: &acts,
                    advantages: &Array2::ones((batch.steps(), 6)),
                },
                Some(&acts),
            )
            .unwrap()
        })
    };
    let (a, b) = (run(1), run(3));
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.grad), bits(&b.grad));
    assert_eq!(
        bits(a.scores.as_ref().unwrap().as_slice().unwrap()),
        bits(b.scores.as_ref().unwrap().as_slice().unwrap())
    );
    // With unit advantages the loss gradient is the sum of the score vectors.
    let sum = a.scores.unwrap().sum_axis(ndarray::Axis(0));
    for (g, s) in a.grad.iter().zip(sum.iter()) {
        assert!((g - s).abs() <= 1e-4 * (1.0 + g.abs()));
    }
}

#[test]
fn pointers_read_both_encoders_at_their_positions() {
    // The decoder input, rebuilt by hand: the forward encoder's state after position p, the
    // backward encoder's after it read the sequence from the end down to p, then the rest.
    let (h, np) = (3, 2);
    let pol = pointer_seq2seq(2, 3, h, np, categorical(3));
    let eps = pointer_episodes(7, 3, &[3, 2], (2, &[4, 2]), None, np);
    let batch = EpisodeBatch::new(&eps).unwrap();
    let p = Policy::<f64>::init_params(&pol, 8);
    let full = pol.forward(&p, &batch).unwrap();
    let rev = pol
        .reverse
        .as_ref()
        .expect("a pointer policy has a backward encoder");
    for (b, e) in eps.iter().enumerate() {
        let ctx = e.context.as_ref().unwrap();
        let n = ctx.nrows();
        let seq = ctx.view().insert_axis(ndarray::Axis(1));
        let fwd = pol.encoder.forward(&p, seq, &[n], None);
        let flipped = Array3::from_shape_fn((n, 1, 2), |(t, _, k)| ctx[[n - 1 - t, k]]);
        let bwd = rev.forward(&p, flipped.view(), &[n], None);
        let steps = e.obs.nrows();
        let mut x = Array3::zeros((steps, 1, np * 2 * h + 1));
        for t in 0..steps {
            for j in 0..np {
                let v = e.obs[[t, j]];
                if v < 0.0 {
                    continue;
                }
                let pos = v as usize;
                for k in 0..h {
                    x[[t, 0, j * 2 * h + k]] = fwd.h[[pos + 1, 0, k]];
                    x[[t, 0, j * 2 * h + h + k]] = bwd.h[[n - pos, 0, k]];
                }
            }
            x[[t, 0, np * 2 * h]] = e.obs[[t, 2]];
        }
        let (h0, c0) = fwd.final_state();
        let dec = pol.decoder.forward(&p, x.view(), &[steps], Some((h0, c0)));
        let out = pol.out.forward3(&p, dec.outputs());
        let dist = Policy::<f64>::head(&pol)
            .dist(&p, out, None, &[steps])
            .unwrap();
        for t in 0..steps {
            for k in 0..3 {
                let (a, f) = (probs(&dist)[[t, 0, k]], probs(&full.dist)[[t, b, k]]);
                assert!((a - f).abs() < 1e-12, "episode {b} step {t}: {a} vs {f}");
            }
        }
    }
    // A position outside the input sequence is an error, in both passes.
    let mut bad = eps.clone();
    bad[1].obs[[0, 1]] = 2.0;
    let bad_batch = EpisodeBatch::new(&bad).unwrap();
    let e = pol.forward(&p, &bad_batch).unwrap_err().to_string();
    assert!(e.contains("not a position"), "{e}");
    let mut st = pol.start(&p, 2, bad_batch.context.as_ref()).unwrap();
    assert!(pol
        .step(&p, &mut st, bad_batch.obs.slice(s![0, .., ..]), None)
        .is_err());
    // More pointers than observation values is refused.
    assert!(Seq2SeqConfig {
        context_dim: 2,
        obs_dim: 1,
        hidden: 2,
        head: categorical(2),
        pointers: 2,
        attention: false,
        embedding: None,
    }
    .build()
    .is_err());
}

#[test]
fn init_is_seeded_and_forget_bias_is_one() {
    let pol = small_seq2seq();
    let a: Vec<f32> = pol.init_params(1);
    let b: Vec<f32> = pol.init_params(1);
    let c: Vec<f32> = pol.init_params(2);
    assert_eq!(a, b);
    assert_ne!(a, c);
    let blk = pol.layout().block("enc.b").unwrap();
    let bias = blk.slice(&a);
    assert!(bias[..5].iter().all(|v| *v == 0.0));
    assert!(bias[5..10].iter().all(|v| *v == 1.0));
    assert!(bias[10..].iter().all(|v| *v == 0.0));
}

#[test]
fn entropy_and_kl() {
    let pol = small_seq2seq();
    let batch = EpisodeBatch::new(&episodes(4, 2, &[3, 2], Some((3, &[2, 2])), None)).unwrap();
    let p = Policy::<f64>::init_params(&pol, 1);
    // Zero output weights give the uniform distribution: entropy = steps * ln 4.
    let mut u = p.clone();
    for name in ["out.w", "out.b"] {
        pol.layout()
            .block(name)
            .unwrap()
            .slice_mut(&mut u)
            .iter_mut()
            .for_each(|v| *v = 0.0);
    }
    let h = pol.entropy(&u, &batch).unwrap();
    assert!((h - 5.0 * 4f64.ln()).abs() < 1e-12);
    assert_eq!(pol.kl(&p, &p, &batch).unwrap(), 0.0);
    let q = Policy::<f64>::init_params(&pol, 2);
    let k = pol.kl(&p, &q, &batch).unwrap();
    assert!(k > 0.0);
    // Gaussian KL against the closed form for equal means.
    let g = mlp(2, &[], Activation::Tanh, gaussian(1, 0.0));
    let b2 = EpisodeBatch::new(&episodes(5, 2, &[2], None, None)).unwrap();
    let p1 = Policy::<f64>::init_params(&g, 3);
    let mut p2 = p1.clone();
    g.layout().block("head.log_std").unwrap().slice_mut(&mut p2)[0] = 0.5;
    let want = 0.5 - 0.0 + (1.0f64) / (2.0 * 1f64.exp()) - 0.5;
    assert!((g.kl(&p1, &p2, &b2).unwrap() - want).abs() < 1e-12);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let pol = small_seq2seq();
    let p = Policy::<f64>::init_params(&pol, 1);
    let batch = EpisodeBatch::new(&episodes(1, 2, &[2], Some((3, &[2])), Some(4))).unwrap();
    // Wrong parameter length.
    assert!(pol.forward(&p[1..], &batch).is_err());
    // Wrong observation width.
    let wrong = EpisodeBatch::new(&episodes(1, 3, &[2], Some((3, &[2])), Some(4))).unwrap();
    assert!(pol.forward(&p, &wrong).is_err());
    // Missing context.
    let noctx = EpisodeBatch::new(&episodes(1, 2, &[2], None, Some(4))).unwrap();
    assert!(pol.forward(&p, &noctx).is_err());
    assert!(pol.start(&p, 1, None).is_err());
    // Context lengths past the padded sequence (hand-edited batch).
    let mut badctx = batch.clone();
    badctx.context.as_mut().unwrap().lengths[0] = 9;
    assert!(pol.forward(&p, &badctx).is_err());
    assert!(pol.start(&p, 1, badctx.context.as_ref()).is_err());
    // Step observations of the wrong shape, a state for another batch size.
    let mut st = pol.start(&p, 1, batch.context.as_ref()).unwrap();
    assert!(pol
        .step(&p, &mut st, Array2::zeros((1, 5)).view(), None)
        .is_err());
    assert!(pol
        .step(&p, &mut st, Array2::zeros((2, 2)).view(), None)
        .is_err());
    // A step with no legal action.
    let mut eps = episodes(1, 2, &[2], Some((3, &[2])), Some(4));
    eps[0].legal.as_mut().unwrap().row_mut(1).fill(false);
    let b = EpisodeBatch::new(&eps).unwrap();
    let e = pol.forward(&p, &b).unwrap_err().to_string();
    assert!(e.contains("no legal action"), "{e}");
    // An illegal action in a log-probability.
    let tr = pol.forward(&p, &batch).unwrap();
    let m = batch.legal.as_ref().unwrap();
    let illegal = (0..4).find(|&k| !m[[0, 0, k]]);
    if let Some(k) = illegal {
        let acts = Actions::Discrete(Array2::from_elem((2, 1), k));
        assert!(tr.dist.log_prob(&acts, &tr.lengths).is_err());
    }
    // Continuous actions for a categorical head, advantages of the wrong shape.
    let acts = Actions::Continuous(Array3::zeros((2, 1, 1)));
    assert!(tr.dist.log_prob(&acts, &tr.lengths).is_err());
    assert!(tr
        .dist
        .expected_advantage(&Array3::zeros((2, 1, 3)), &tr.lengths)
        .is_err());
    // Mismatched episodes.
    let mut mixed = episodes(1, 2, &[2, 2], Some((3, &[2, 2])), Some(4));
    mixed[1].legal = None;
    assert!(EpisodeBatch::new(&mixed).is_err());
    mixed[1].obs = Array2::zeros((0, 2));
    assert!(EpisodeBatch::new(&mixed).is_err());
    // Invalid configs.
    let bad = [
        Seq2SeqConfig {
            context_dim: 0,
            obs_dim: 2,
            hidden: 3,
            head: HeadConfig::Categorical { actions: 2 },
            pointers: 0,
            attention: false,
            embedding: None,
        }
        .build()
        .err(),
        Seq2SeqConfig {
            context_dim: 2,
            obs_dim: 2,
            hidden: 3,
            head: HeadConfig::Categorical { actions: 0 },
            pointers: 0,
            attention: false,
            embedding: None,
        }
        .build()
        .err(),
    ];
    assert!(bad.iter().all(|e| e.is_some()));
    assert!(MlpPolicyConfig {
        obs_dim: 2,
        hidden: vec![0],
        activation: Activation::Relu,
        head: HeadConfig::Categorical { actions: 2 }
    }
    .build()
    .is_err());
    for cell in [Cell::Lstm, Cell::Gru] {
        assert!(RecurrentPolicyConfig {
            obs_dim: 2,
            hidden: 2,
            head: HeadConfig::Gaussian {
                dim: 1,
                init_log_std: f64::NAN
            }
        }
        .build(cell)
        .is_err());
        assert!(RecurrentPolicyConfig {
            obs_dim: 2,
            hidden: 0,
            head: HeadConfig::Categorical { actions: 2 }
        }
        .build(cell)
        .is_err());
    }
    // A trace of one core is refused by the other.
    let (l, g) = (lstm(2, 3, categorical(2)), gru(2, 3, categorical(2)));
    let batch = EpisodeBatch::new(&episodes(2, 2, &[3, 2], None, None)).unwrap();
    let pl = Policy::<f64>::init_params(&l, 1);
    let pg = Policy::<f64>::init_params(&g, 1);
    let trace = l.forward(&pl, &batch).unwrap();
    let zero = HeadGrad {
        d_out: Array3::zeros((3, 2, 2)),
        d_log_std: None,
    };
    let ch = [Channel {
        grad: &zero,
        reduce: Reduce::Sum,
    }];
    assert!(g.backward(&pg, &batch, &trace, &ch).is_err());
}

#[test]
fn reused_buffers_are_overwritten_not_added_to() {
    let pol = small_seq2seq();
    let batch =
        EpisodeBatch::new(&episodes(9, 2, &[4, 6, 2], Some((3, &[3, 1, 4])), Some(4))).unwrap();
    let p = Policy::<f64>::init_params(&pol, 2);
    let tr = pol.forward(&p, &batch).unwrap();
    let adv = advantages3(3, &batch, 4);
    let (_, g) = tr.dist.expected_advantage(&adv, &tr.lengths).unwrap();
    let ch = [
        Channel {
            grad: &g,
            reduce: Reduce::Sum,
        },
        Channel {
            grad: &g,
            reduce: Reduce::PerEpisode,
        },
    ];
    let fresh = pol.backward(&p, &batch, &tr, &ch).unwrap();
    let d = pol.layout().len();
    // Buffers full of garbage (NaN) of the right shapes must come back equal to fresh ones.
    let mut outs = vec![
        GradOut::Sum(vec![f64::NAN; d]),
        GradOut::PerEpisode(Array2::from_elem((3, d), f64::NAN)),
    ];
    pol.backward_into(&p, &batch, &tr, &ch, &mut outs).unwrap();
    assert_eq!(
        outs[0].clone().into_sum().unwrap(),
        fresh[0].clone().into_sum().unwrap()
    );
    assert_eq!(
        outs[1].clone().into_rows().unwrap(),
        fresh[1].clone().into_rows().unwrap()
    );
    // Wrong-shaped buffers are replaced, extra ones dropped.
    let mut outs = vec![
        GradOut::PerEpisode(Array2::zeros((1, 1))),
        GradOut::Sum(vec![1.0; 3]),
        GradOut::Sum(vec![]),
    ];
    pol.backward_into(&p, &batch, &tr, &ch, &mut outs).unwrap();
    assert_eq!(outs.len(), 2);
    assert_eq!(
        outs[0].clone().into_sum().unwrap(),
        fresh[0].clone().into_sum().unwrap()
    );
    assert_eq!(
        outs[1].clone().into_rows().unwrap(),
        fresh[1].clone().into_rows().unwrap()
    );
    // gradients_reusing with a garbage buffer gives the same scores as gradients.
    let acts = Actions::from_episodes(&sample_actions(4, &tr.dist, &batch.lengths), batch.steps())
        .unwrap();
    let obj = Objective::ExpectedAdvantage(&adv);
    let a = pol.gradients(&p, &batch, &obj, Some(&acts)).unwrap();
    let b = pol
        .gradients_reusing(
            &p,
            &batch,
            &obj,
            Some(&acts),
            Some(Array2::from_elem((3, d), f64::NAN)),
        )
        .unwrap();
    assert_eq!(a.scores, b.scores);
    assert_eq!(a.grad, b.grad);
}

#[test]
fn gaussian_head_reused_buffers_zero_untouched_blocks() {
    // The log-std block gets no op when a channel has no log-std gradient (Eq. 7-style
    // hand-made head gradient): a reused buffer must still come back zero there.
    let pol = lstm(2, 3, gaussian(2, 0.0));
    let batch = EpisodeBatch::new(&episodes(2, 2, &[3, 2], None, None)).unwrap();
    let p = Policy::<f64>::init_params(&pol, 1);
    let tr = pol.forward(&p, &batch).unwrap();
    let g = HeadGrad {
        d_out: Array3::from_elem((3, 2, 2), 0.5),
        d_log_std: None,
    };
    let ch = [Channel {
        grad: &g,
        reduce: Reduce::PerEpisode,
    }];
    let d = pol.layout().len();
    let mut outs = vec![GradOut::PerEpisode(Array2::from_elem((2, d), f64::NAN))];
    pol.backward_into(&p, &batch, &tr, &ch, &mut outs).unwrap();
    let rows = outs[0].clone().into_rows().unwrap();
    let ls = pol.layout().block("head.log_std").unwrap();
    for r in 0..2 {
        assert!(ls
            .slice(rows.row(r).as_slice().unwrap())
            .iter()
            .all(|v| *v == 0.0));
        assert!(rows.row(r).iter().all(|v| v.is_finite()));
    }
}

#[test]
fn padding_in_hand_made_head_gradients_is_ignored_and_shapes_are_checked() {
    let pol = mlp(2, &[3], Activation::Tanh, gaussian(2, 0.0));
    let batch = EpisodeBatch::new(&episodes(3, 2, &[3, 1], None, None)).unwrap();
    let p = Policy::<f64>::init_params(&pol, 1);
    let tr = pol.forward(&p, &batch).unwrap();
    let clean = HeadGrad {
        d_out: Array3::from_shape_fn(
            (3, 2, 2),
            |(t, b, _)| if t < batch.lengths[b] { 0.3 } else { 0.0 },
        ),
        d_log_std: Some(Array3::from_shape_fn((3, 2, 2), |(t, b, _)| {
            if t < batch.lengths[b] {
                -0.2
            } else {
                0.0
            }
        })),
    };
    let dirty = HeadGrad {
        d_out: Array3::from_elem((3, 2, 2), 0.3),
        d_log_std: Some(Array3::from_elem((3, 2, 2), -0.2)),
    };
    for reduce in [Reduce::Sum, Reduce::PerEpisode] {
        let a = pol
            .backward(
                &p,
                &batch,
                &tr,
                &[Channel {
                    grad: &clean,
                    reduce,
                }],
            )
            .unwrap();
        let b = pol
            .backward(
                &p,
                &batch,
                &tr,
                &[Channel {
                    grad: &dirty,
                    reduce,
                }],
            )
            .unwrap();
        match (&a[0], &b[0]) {
            (GradOut::Sum(x), GradOut::Sum(y)) => assert_eq!(x, y),
            (GradOut::PerEpisode(x), GradOut::PerEpisode(y)) => assert_eq!(x, y),
            _ => panic!("kinds differ"),
        }
    }
    let wrong = HeadGrad {
        d_out: Array3::zeros((3, 2, 3)),
        d_log_std: None,
    };
    assert!(pol
        .backward(
            &p,
            &batch,
            &tr,
            &[Channel {
                grad: &wrong,
                reduce: Reduce::Sum
            }]
        )
        .is_err());
    let other = EpisodeBatch::new(&episodes(3, 2, &[2, 2], None, None)).unwrap();
    assert!(pol
        .backward(
            &p,
            &other,
            &tr,
            &[Channel {
                grad: &clean,
                reduce: Reduce::Sum
            }]
        )
        .is_err());
}
