//! The parsing task through the generic Task interface: the expert parses perfectly, Q* is
//! the running loss plus the oracle cost, observations have the promised layout.

use aggrevated::learn::{FeatureSet, ParseInstance, ParsingTask, Task};
use aggrevated::parse::ArcEager;
use aggrevated::tree::DepTree;
use ndarray::Array2;

fn instance(heads: &[usize], dim: usize) -> ParseInstance {
    let n = heads.len();
    let appearance = Array2::from_shape_fn((n, dim), |(i, j)| (i * 10 + j) as f32);
    let geometry = Array2::from_shape_fn((n, 5), |(i, j)| {
        if j == 3 {
            1.0
        } else {
            i as f32 + j as f32 * 0.1
        }
    });
    ParseInstance::new(
        format!("{heads:?}"),
        appearance,
        Some(geometry),
        DepTree::new(heads.to_vec(), None).unwrap(),
    )
    .unwrap()
}

fn task(features: FeatureSet) -> ParsingTask {
    let inst = vec![
        instance(&[2, 0, 2], 4),
        instance(&[0, 1], 4),
        instance(&[2, 4, 2, 0, 4], 4),
    ];
    ParsingTask::new(ArcEager::unlabelled(), inst, features).unwrap()
}

#[test]
fn expert_rollouts_are_perfect_and_q_matches_costs() {
    let t = task(FeatureSet::paper_mlp().with_geometry());
    let mut q = vec![0f32; t.num_actions()];
    let mut legal = vec![false; t.num_actions()];
    let mut obs = vec![0f32; t.obs_dim()];
    let mut outcomes = Vec::new();
    for i in 0..t.len() {
        let mut s = t.reset(i, 0);
        // One deliberate mistake first where possible: SHIFT twice on "x + 1" loses x <- +.
        let mut steps = 0;
        while !t.is_done(&s) {
            t.observe(&s, &mut obs);
            assert!(obs.iter().all(|v| v.is_finite()));
            t.legal(&s, &mut legal);
            t.expert_q(&s, &mut q);
            let a = if i == 0 && steps == 1 {
                0
            } else {
                t.expert_action(&s)
            };
            assert!(legal[a]);
            let min = q.iter().cloned().fold(f32::INFINITY, f32::min);
            assert_eq!(
                min, s.lost as f32,
                "the expert's continuation loses nothing more"
            );
            for (k, &l) in legal.iter().enumerate() {
                assert_eq!(l, q[k].is_finite(), "illegal actions have infinite Q");
            }
            let before = s.lost as f32;
            let cost = t.step(&mut s, a);
            assert_eq!(q[a], before + cost as f32);
            steps += 1;
        }
        outcomes.push(t.outcome(&s));
    }
    assert_eq!(outcomes[0].cost, 1.0);
    assert_eq!(outcomes[1].cost, 0.0);
    assert_eq!(outcomes[2].cost, 0.0);
    assert_eq!(t.metric(&outcomes), 1.0 - 1.0 / 10.0);
}

#[test]
fn observation_layout() {
    // Paper seq2seq features: three slots of (presence + 4 appearance) and one direction flag.
    let t = task(FeatureSet::paper_seq2seq());
    assert_eq!(t.obs_dim(), 3 * 5 + 1);
    assert_eq!(t.context_dim(), 4);
    let mut s = t.reset(0, 0);
    let mut obs = vec![0f32; t.obs_dim()];
    t.observe(&s, &mut obs);
    // Empty stack, buffer front = token 1 (row 0), no arcs.
    assert_eq!(
        obs,
        vec![0., 0., 0., 0., 0., 1., 0., 1., 2., 3., 0., 0., 0., 0., 0., 0.]
    );
    for _ in 0..2 {
        // SHIFT, then LEFT-ARC: 1 <- 2.
        let a = t.expert_action(&s);
        t.step(&mut s, a);
    }
    t.observe(&s, &mut obs);
    assert_eq!(
        &obs[5..10],
        &[1., 10., 11., 12., 13.],
        "buffer front is token 2"
    );
    assert_eq!(
        &obs[10..16],
        &[1., 0., 1., 2., 3., 0.],
        "last arc: dependent 1, head to its right"
    );

    let g = task(FeatureSet::paper_mlp().with_geometry());
    assert_eq!(g.obs_dim(), 9 * (1 + 4 + 5) + 3 + 5 + 4);
    assert_eq!(g.context_dim(), 9);
}

#[test]
fn bad_instances_are_refused_and_non_projective_ones_lifted() {
    let n = 3;
    let gold = DepTree::new(vec![2, 0, 2], None).unwrap();
    let e = ParseInstance::new("e", Array2::zeros((n - 1, 4)), None, gold.clone()).unwrap_err();
    assert_eq!(e.to_string(), "e: 2 feature rows for 3 tokens");
    let mut nan = Array2::zeros((n, 4));
    nan[[1, 1]] = f32::NAN;
    assert!(ParseInstance::new("e", nan, None, gold.clone()).is_err());
    let plain = ParseInstance::new("p", Array2::zeros((n, 4)), None, gold).unwrap();
    let e = ParsingTask::new(
        ArcEager::unlabelled(),
        vec![plain],
        FeatureSet::paper_mlp().with_geometry(),
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("asks for geometry"), "{e}");
    // A non-projective tree is lifted for the oracle; the expert's parse then misses exactly
    // the lifted arc, counted against the original tree.
    let gold = DepTree::new(vec![2, 0, 1], None).unwrap();
    let np = ParseInstance::new("np", Array2::zeros((3, 4)), None, gold).unwrap();
    let t = ParsingTask::new(ArcEager::unlabelled(), vec![np], FeatureSet::paper_mlp()).unwrap();
    let mut s = t.reset(0, 0);
    while !t.is_done(&s) {
        let a = t.expert_action(&s);
        t.step(&mut s, a);
    }
    assert_eq!(t.outcome(&s).cost, 1.0);
}
