//! Embedding tables in front of the seq2seq encoder(s): the lookup, the layout and init, batch
//! consistency, bad ids, input dropout and the config's serialisation. Their gradients are
//! checked against finite differences in nn_grad.rs, stepping against forward in nn_policy.rs.

mod nn_common;

use aggrevated::imitation::policy::input_dropout;
use aggrevated::nn::*;
use ndarray::{s, Array2, Array3, Axis};
use nn_common::*;

const TABLES: [(usize, usize); 2] = [(5, 2), (3, 3)];

fn probs(d: &DistBatch<f64>) -> &Array3<f64> {
    match d {
        DistBatch::Categorical { probs, .. } => probs,
        _ => panic!("categorical expected"),
    }
}

/// Episodes for a policy reading 2 ids and 2 dense values, with `pointers` pointed values.
fn id_episodes(seed: u64, pointers: usize) -> Vec<Episode<f64>> {
    let mut eps = pointer_episodes(seed, 4, &[4, 6, 2], (4, &[3, 1, 4]), Some(4), pointers);
    with_ids(seed, &mut eps, &[5, 3]);
    eps
}

#[test]
fn lookup_gives_each_tables_row_then_the_dense_values() {
    let pol = embedding_seq2seq(4, 4, 3, 0, false, categorical(4), &TABLES);
    let p = Policy::<f64>::init_params(&pol, 1);
    let batch = EpisodeBatch::new(&id_episodes(1, 0)).unwrap();
    let ctx = batch.context.as_ref().unwrap();
    let emb = pol.embedding.as_ref().unwrap();
    assert_eq!(
        (emb.ids(), emb.embedded_width(), emb.output_width(4)),
        (2, 5, 7)
    );
    let x = emb.lookup(&p, ctx.seq.view(), &ctx.lengths).unwrap();
    assert_eq!(x.dim(), (4, 3, 7));
    let t0 = pol.layout().block("emb_t0").unwrap().view(&p);
    let t1 = pol.layout().block("emb_t1").unwrap().view(&p);
    for (t, b) in ndarray::indices((4, 3)) {
        let (row, raw) = (x.slice(s![t, b, ..]), ctx.seq.slice(s![t, b, ..]));
        if t >= ctx.lengths[b] {
            assert!(row.iter().all(|v| *v == 0.0), "padding ({t}, {b})");
            continue;
        }
        assert_eq!(row.slice(s![..2]), t0.row(raw[0] as usize));
        assert_eq!(row.slice(s![2..5]), t1.row(raw[1] as usize));
        assert_eq!(row.slice(s![5..]), raw.slice(s![2..]));
    }
}

#[test]
fn tables_come_last_in_the_layout_and_the_init() {
    // Without the tables, the same policy reading 7 dense values: the same blocks and values
    // up to the tables, which are appended (model files without them load unchanged).
    for (pointers, attention) in [(0, false), (2, true)] {
        let pol = embedding_seq2seq(4, 4, 3, pointers, attention, categorical(4), &TABLES);
        let plain = attention_seq2seq(7, 4, 3, pointers, attention, categorical(4));
        let (lb, pb) = (pol.layout().blocks(), plain.layout().blocks());
        assert_eq!(&lb[..pb.len()], pb);
        let names: Vec<_> = lb[pb.len()..]
            .iter()
            .map(|b| (&b.name[..], b.rows, b.cols))
            .collect();
        assert_eq!(names, [("emb_t0", 5, 2), ("emb_t1", 3, 3)]);
        let (a, b): (Vec<f64>, Vec<f64>) = (pol.init_params(3), plain.init_params(3));
        assert_eq!(&a[..b.len()], &b[..]);
        assert_eq!(a, Policy::<f64>::init_params(&pol, 3));
        assert_ne!(a, Policy::<f64>::init_params(&pol, 4));
    }
    // N(0, 1/dim): a large table's entries have mean 0 and variance 1/dim.
    let pol = embedding_seq2seq(2, 2, 2, 0, false, categorical(2), &[(4000, 4)]);
    let p = Policy::<f64>::init_params(&pol, 5);
    let v = pol.layout().block("emb_t0").unwrap().slice(&p);
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    assert!(
        mean.abs() < 0.01 && (var - 0.25).abs() < 0.01,
        "{mean} {var}"
    );
}

fn per_episode(g: &HeadGrad<f64>) -> [Channel<'_, f64>; 1] {
    [Channel {
        grad: g,
        reduce: Reduce::PerEpisode,
    }]
}

#[test]
fn a_batch_gives_each_episode_what_it_gives_alone() {
    for (pointers, attention) in [(0, false), (0, true), (2, false), (2, true)] {
        let pol = embedding_seq2seq(4, 4, 3, pointers, attention, categorical(4), &TABLES);
        let p = Policy::<f64>::init_params(&pol, 2);
        let eps = id_episodes(3, pointers);
        let batch = EpisodeBatch::new(&eps).unwrap();
        let full = pol.forward(&p, &batch).unwrap();
        let acts = sample_actions(4, &full.dist, &batch.lengths);
        let all = Actions::from_episodes(&acts, batch.steps()).unwrap();
        let (_, g) = full.dist.score(&all, &full.lengths).unwrap();
        let rows = pol.backward(&p, &batch, &full, &per_episode(&g)).unwrap();
        let rows = rows[0].clone().into_rows().unwrap();
        for (b, e) in eps.iter().enumerate() {
            let one = EpisodeBatch::new(std::slice::from_ref(e)).unwrap();
            let alone = pol.forward(&p, &one).unwrap();
            let n = one.lengths[0];
            let (pa, pf) = (probs(&alone.dist), probs(&full.dist));
            for (t, k) in ndarray::indices((n, 4)) {
                let (a, f) = (pa[[t, 0, k]], pf[[t, b, k]]);
                assert!((a - f).abs() < 1e-12, "episode {b} step {t}: {a} vs {f}");
            }
            let act = Actions::from_episodes(&acts[b..b + 1], n).unwrap();
            let (_, ga) = alone.dist.score(&act, &alone.lengths).unwrap();
            let ra = pol.backward(&p, &one, &alone, &per_episode(&ga)).unwrap();
            let ra = ra[0].clone().into_rows().unwrap();
            for (x, y) in rows.row(b).iter().zip(ra.row(0).iter()) {
                assert!((x - y).abs() <= 1e-12 * (1.0 + x.abs()), "{x} vs {y}");
            }
        }
    }
}

#[test]
fn a_value_that_is_not_an_id_is_an_error_naming_it() {
    let pol = embedding_seq2seq(4, 4, 3, 2, true, categorical(4), &TABLES);
    let p = Policy::<f64>::init_params(&pol, 1);
    for (col, v) in [(0, -1.0), (0, 0.5), (0, 5.0), (1, 3.0), (1, 1e30)] {
        let mut eps = id_episodes(5, 2);
        eps[2].context.as_mut().unwrap()[[1, col]] = v;
        let batch = EpisodeBatch::new(&eps).unwrap();
        let want = [format!("`t{col}`"), format!("value {v} "), "step 1".into()];
        let e = pol.forward(&p, &batch).unwrap_err().to_string();
        assert!(want.iter().all(|w| e.contains(w)), "{e}");
        let e = pol.start(&p, 3, batch.context.as_ref()).unwrap_err();
        assert!(want.iter().all(|w| e.to_string().contains(w)), "{e}");
    }
    // Padding is not read; a NaN in a hand-made context is an error too.
    let batch = EpisodeBatch::new(&id_episodes(5, 2)).unwrap();
    let mut padded = batch.clone();
    padded.context.as_mut().unwrap().seq[[3, 1, 0]] = -7.0;
    assert!(pol.forward(&p, &padded).is_ok());
    let mut nan = batch.clone();
    nan.context.as_mut().unwrap().seq[[0, 0, 1]] = f64::NAN;
    assert!(pol.forward(&p, &nan).is_err());
    // A trace with looked-up inputs is refused by a policy without tables.
    let tr = pol.forward(&p, &batch).unwrap();
    let plain = attention_seq2seq(7, 4, 3, 2, true, categorical(4));
    let q = Policy::<f64>::init_params(&plain, 1);
    let g = tr
        .dist
        .expected_advantage(&advantages3(1, &batch, 4), &tr.lengths)
        .unwrap()
        .1;
    let e = plain
        .backward(&q, &batch, &tr, &per_episode(&g))
        .unwrap_err();
    assert!(e.to_string().contains("other embedding tables"), "{e}");
    let emb = pol.embedding.as_ref().unwrap();
    assert!(emb
        .lookup(&p[..10], Array3::zeros((2, 1, 4)).view(), &[2])
        .is_err());
    assert!(emb
        .lookup(&p, Array3::zeros((2, 1, 1)).view(), &[2])
        .is_err());
    assert!(emb
        .lookup(&p, Array3::zeros((2, 1, 4)).view(), &[2, 2])
        .is_err());
    // Bad configs are refused at build.
    let build = |context_dim, tables: Vec<TableConfig>| {
        Seq2SeqConfig {
            context_dim,
            obs_dim: 2,
            hidden: 2,
            head: categorical(2),
            pointers: 0,
            attention: false,
            embedding: Some(EmbeddingConfig { tables }),
        }
        .build()
    };
    let t = |name: &str, rows, dim| TableConfig {
        name: name.into(),
        rows,
        dim,
    };
    assert!(build(2, vec![t("a", 3, 2), t("b", 2, 2)]).is_ok());
    let bad = [
        (1, vec![t("a", 3, 2), t("b", 2, 2)], "more than the context"),
        (2, vec![t("a", 3, 2), t("a", 2, 2)], "twice"),
        (2, vec![t("", 3, 2)], "no name"),
        (2, vec![t("a", 0, 2)], "positive"),
        (2, vec![t("a", 3, 0)], "positive"),
        (2, vec![t("a", usize::MAX, 2)], "too large"),
        (2, vec![], "at least one"),
    ];
    for (cd, tables, msg) in bad {
        let e = build(cd, tables).unwrap_err().to_string();
        assert!(e.contains(msg), "{e}");
    }
}

#[test]
fn reused_buffers_and_thread_counts_do_not_change_the_tables_gradients() {
    let pol = embedding_seq2seq(4, 4, 3, 2, true, categorical(4), &TABLES);
    let batch = EpisodeBatch::new(&id_episodes(6, 2)).unwrap();
    let p = Policy::<f64>::init_params(&pol, 2);
    let tr = pol.forward(&p, &batch).unwrap();
    let (_, g) = tr
        .dist
        .expected_advantage(&advantages3(3, &batch, 4), &tr.lengths)
        .unwrap();
    let ch = [Reduce::Sum, Reduce::PerEpisode].map(|reduce| Channel { grad: &g, reduce });
    let fresh = pol.backward(&p, &batch, &tr, &ch).unwrap();
    let d = pol.layout().len();
    let mut outs = vec![
        GradOut::Sum(vec![f64::NAN; d]),
        GradOut::PerEpisode(Array2::from_elem((3, d), f64::NAN)),
    ];
    pol.backward_into(&p, &batch, &tr, &ch, &mut outs).unwrap();
    let sum = outs[0].clone().into_sum().unwrap();
    let rows = outs[1].clone().into_rows().unwrap();
    assert_eq!(sum, fresh[0].clone().into_sum().unwrap());
    assert_eq!(rows, fresh[1].clone().into_rows().unwrap());
    // The rows sum to the summed gradient; a table row no episode read gets nothing.
    for (a, b) in sum.iter().zip(rows.sum_axis(Axis(0)).iter()) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + a.abs()), "{a} vs {b}");
    }
    let t0 = pol.layout().block("emb_t0").unwrap();
    assert!(t0.slice(&sum).iter().any(|v| *v != 0.0));

    // Per-episode rows in f32 are bit-identical at 1 and 3 threads.
    let eps: Vec<Episode<f32>> = id_episodes(7, 2)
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
            let adv = Array3::from_elem((batch.steps(), 3, 4), 0.5f32);
            let (_, g) = tr.dist.expected_advantage(&adv, &tr.lengths).unwrap();
            let ch = [Channel {
                grad: &g,
                reduce: Reduce::PerEpisode,
            }];
            let out = pol.backward(&p, &batch, &tr, &ch).unwrap();
            out[0].clone().into_rows().unwrap()
        })
    };
    let bits = |a: Array2<f32>| a.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(run(1)), bits(run(3)));
}

#[test]
fn input_dropout_leaves_the_id_columns_alone() {
    let pol = embedding_seq2seq(5, 4, 3, 2, false, categorical(4), &TABLES);
    let mut eps = pointer_episodes(8, 4, &[30, 40], (5, &[30, 40]), Some(4), 2);
    with_ids(8, &mut eps, &[5, 3]);
    let eps: Vec<Episode<f32>> = eps
        .iter()
        .map(|e| Episode {
            context: e.context.as_ref().map(|c| c.mapv(|v| v as f32)),
            obs: e.obs.mapv(|v| v as f32),
            legal: e.legal.clone(),
        })
        .collect();
    let batch = EpisodeBatch::new(&eps).unwrap();
    let mut dropped = batch.clone();
    input_dropout(&pol, &mut dropped, 0.5, 9);
    let (c, dc) = (batch.context.unwrap(), dropped.context.as_ref().unwrap());
    assert_eq!(dc.seq.slice(s![.., .., ..2]), c.seq.slice(s![.., .., ..2]));
    let dense = c.seq.slice(s![.., .., 2..]);
    let zeroed = ndarray::Zip::from(&dense)
        .and(dc.seq.slice(s![.., .., 2..]))
        .fold(0, |n, &a, &b| n + usize::from(a != 0.0 && b == 0.0));
    assert!(zeroed > 40, "only {zeroed} dense values dropped");
    // The ids still look up: the dropped batch runs.
    let p: Vec<f32> = pol.init_params(1);
    assert!(pol.forward(&p, &dropped).is_ok());
}

#[test]
fn a_config_without_embedding_is_written_and_laid_out_as_before() {
    let plain = Seq2SeqConfig {
        context_dim: 6,
        obs_dim: 4,
        hidden: 3,
        head: categorical(4),
        pointers: 0,
        attention: false,
        embedding: None,
    };
    let json = serde_json::to_string(&Architecture::Seq2Seq(plain.clone())).unwrap();
    let before = r#"{"type":"seq2seq","context_dim":6,"obs_dim":4,"hidden":3,"head":{"kind":"categorical","actions":4}}"#;
    assert_eq!(json, before);
    assert_eq!(
        serde_json::from_str::<Architecture>(before).unwrap(),
        Architecture::Seq2Seq(plain.clone())
    );
    // enc 6x12 + 3x12 + 12, dec 4x12 + 3x12 + 12, out 3x4 + 4.
    assert_eq!(plain.build().unwrap().layout().len(), 232);
    let pointed = Seq2SeqConfig {
        context_dim: 5,
        pointers: 1,
        attention: true,
        ..plain.clone()
    };
    // enc and enc_rev 5x12 + 3x12 + 12 each, dec 9x12 + 3x12 + 12, out 9x4 + 4, att 3x6 + 6.
    assert_eq!(pointed.build().unwrap().layout().len(), 436);

    // With tables: written, read back, and a model file of it round-trips.
    let with = Seq2SeqConfig {
        context_dim: 4,
        embedding: Some(embedding_config(&TABLES)),
        ..plain
    };
    let json = serde_json::to_string(&with).unwrap();
    assert!(json.ends_with(
        r#""embedding":{"tables":[{"name":"t0","rows":5,"dim":2},{"name":"t1","rows":3,"dim":3}]}}"#
    ));
    assert_eq!(serde_json::from_str::<Seq2SeqConfig>(&json).unwrap(), with);
    let pol = with.build().unwrap();
    let actions = (0..4).map(|i| format!("a{i}")).collect();
    let m = Model::new(
        &pol,
        pol.init_params(2),
        "t",
        actions,
        serde_json::json!({}),
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("aggrevated-emb-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("m.json");
    m.save(&path).unwrap();
    let back = Model::load(&path).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(back, m);
    assert_eq!(back.policy().unwrap().num_params(), pol.layout().len());
}
