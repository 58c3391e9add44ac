//! Ensembles on the parsing task with hand-written actors: the stacked task lays the members'
//! observations side by side, each member reads only its own columns, the combined
//! distribution is the renormalised geometric mean, and one member decides as it would alone.

mod learn_common;

use aggrevated::imitation::ensemble::{EnsembleActor, StackedTask};
use aggrevated::imitation::rollout::{rollout, Actor, Record, RollIn};
use aggrevated::imitation::task::prelude::*;
use aggrevated::parsing::{FeatureSet, ParsingTask};
use aggrevated::Result;
use learn_common::{parsing_task, TREES};
use ndarray::{Array2, ArrayView2};

/// Fixed preferences over the legal actions (`weights[a]`, renormalised), checking that it is
/// handed observations and input sequences of its own width.
struct Fixed {
    weights: Vec<f32>,
    obs_dim: usize,
    context_dim: usize,
}

impl Actor for Fixed {
    type Memory = ();
    fn start(&self, contexts: &[Option<ArrayView2<'_, f32>>]) -> Result<()> {
        for c in contexts {
            assert_eq!(c.unwrap().ncols(), self.context_dim);
        }
        Ok(())
    }
    fn probs(
        &self,
        _: &mut (),
        obs: ArrayView2<'_, f32>,
        legal: ArrayView2<'_, bool>,
    ) -> Result<Array2<f32>> {
        assert_eq!(obs.ncols(), self.obs_dim);
        let mut p = Array2::zeros(legal.dim());
        for (mut row, l) in p.rows_mut().into_iter().zip(legal.rows()) {
            for (a, (v, &ok)) in row.iter_mut().zip(l).enumerate() {
                *v = if ok { self.weights[a] } else { 0.0 };
            }
            let s: f32 = row.sum();
            row.mapv_inplace(|v| v / s);
        }
        Ok(p)
    }
    fn select(&self, _: &(), _: &[usize]) -> Result<()> {
        Ok(())
    }
}

#[test]
fn stacked_observations_are_the_members_side_by_side() {
    let a = parsing_task(FeatureSet::paper_mlp(), 3, &TREES);
    let b = parsing_task(FeatureSet::paper_seq2seq(), 2, &TREES);
    let (da, db) = (a.obs_dim(), b.obs_dim());
    let (ca, cb) = (a.context_dim(), b.context_dim());
    let st = StackedTask::new(vec![a, b]).unwrap();
    assert_eq!(st.obs_dim(), da + db);
    assert_eq!(st.context_dim(), ca + cb);
    assert_eq!(st.obs_columns(1), da..da + db);
    let m = st.members();
    let mut s = st.reset(2, 0);
    let (mut sa, mut sb) = (m[0].reset(2, 0), m[1].reset(2, 0));
    let c = st.context(&s).unwrap();
    assert_eq!(c.slice(ndarray::s![.., ..ca]), m[0].context(&sa).unwrap());
    assert_eq!(c.slice(ndarray::s![.., ca..]), m[1].context(&sb).unwrap());
    let mut legal = vec![false; st.num_actions()];
    while !st.is_done(&s) {
        let mut all = vec![0f32; st.obs_dim()];
        st.observe(&s, &mut all);
        let (mut oa, mut ob) = (vec![0f32; da], vec![0f32; db]);
        m[0].observe(&sa, &mut oa);
        m[1].observe(&sb, &mut ob);
        assert_eq!(&all[..da], &oa[..]);
        assert_eq!(&all[da..], &ob[..]);
        st.legal(&s, &mut legal);
        let act = m[0].expert_action(&sa);
        assert!(legal[act]);
        assert_eq!(
            st.step(&mut s, act).unwrap(),
            m[0].step(&mut sa, act).unwrap()
        );
        m[1].step(&mut sb, act).unwrap();
    }
    assert_eq!(
        st.outcome(&s).cost,
        0.0,
        "the expert's actions parse perfectly"
    );
}

#[test]
fn the_ensemble_is_the_renormalised_geometric_mean() {
    let a = parsing_task(FeatureSet::paper_mlp(), 3, &TREES);
    let b = parsing_task(FeatureSet::paper_seq2seq(), 2, &TREES);
    let actors = [
        Fixed {
            weights: vec![8.0, 1.0, 1.0, 1.0],
            obs_dim: a.obs_dim(),
            context_dim: a.context_dim(),
        },
        Fixed {
            weights: vec![1.0, 2.0, 4.0, 1.0],
            obs_dim: b.obs_dim(),
            context_dim: b.context_dim(),
        },
    ];
    let st = StackedTask::new(vec![a, b]).unwrap();
    let ens = EnsembleActor::new(&st, actors.iter().collect()).unwrap();
    let s = st.reset(3, 0);
    let mut mem = ens.start(&[st.context(&s)]).unwrap();
    let mut obs = vec![0f32; st.obs_dim()];
    st.observe(&s, &mut obs);
    let obs = Array2::from_shape_vec((1, obs.len()), obs).unwrap();
    let legal = Array2::from_shape_vec((1, 4), vec![true, false, true, true]).unwrap();
    let p = ens.probs(&mut mem, obs.view(), legal.view()).unwrap();
    // Members: (8, -, 1, 1)/10 and (1, -, 4, 1)/6; geometric mean (sqrt 8, 0, 2, 1), renormalised.
    let g = [8f32.sqrt(), 0.0, 2.0, 1.0];
    let total: f32 = g.iter().sum();
    for (got, want) in p.row(0).iter().zip(g.iter().map(|v| v / total)) {
        assert!((got - want).abs() < 1e-6, "{p:?} against {g:?}");
    }
}

#[test]
fn one_member_decides_as_it_would_alone() {
    let actor = Fixed {
        weights: vec![1.0, 3.0, 2.0, 5.0],
        obs_dim: parsing_task(FeatureSet::paper_mlp(), 3, &TREES).obs_dim(),
        context_dim: 3,
    };
    let alone = parsing_task(FeatureSet::paper_mlp(), 3, &TREES);
    let st = StackedTask::new(vec![parsing_task(FeatureSet::paper_mlp(), 3, &TREES)]).unwrap();
    let ens = EnsembleActor::new(&st, vec![&actor]).unwrap();
    let all: Vec<usize> = (0..alone.len()).collect();
    for roll_in in [RollIn::Greedy, RollIn::Mixture { alpha: 0.3 }] {
        let record = Record {
            expert_q: true,
            expert_action: true,
        };
        let x = rollout(&alone, Some(&actor), &all, roll_in, record, 5, 2).unwrap();
        let y = rollout(&st, Some(&ens), &all, roll_in, record, 5, 1).unwrap();
        for (x, y) in x.iter().zip(&y) {
            assert_eq!(x.actions, y.actions);
            assert_eq!(x.costs, y.costs);
            assert_eq!(x.probs, y.probs);
            assert_eq!(x.expert_q, y.expert_q);
            assert_eq!(x.obs, y.obs);
        }
    }
}

#[test]
fn members_must_agree_on_the_instances() {
    let a = parsing_task(FeatureSet::paper_mlp(), 3, &TREES);
    let short = parsing_task(FeatureSet::paper_mlp(), 3, &TREES[..3]);
    let err = StackedTask::new(vec![a, short]).err().unwrap().to_string();
    assert!(
        err.contains("member 1") && err.contains("3 instances"),
        "{err}"
    );
    let other = parsing_task(
        FeatureSet::paper_mlp(),
        3,
        &[&[0, 1], &[2, 0, 2], TREES[2], TREES[3]],
    );
    let err = StackedTask::new(vec![
        parsing_task(FeatureSet::paper_mlp(), 3, &TREES),
        other,
    ])
    .err()
    .unwrap()
    .to_string();
    assert!(err.contains("instance 0"), "{err}");
    assert!(StackedTask::<ParsingTask>::new(vec![]).is_err());
    let st = StackedTask::new(vec![parsing_task(FeatureSet::paper_mlp(), 3, &TREES)]).unwrap();
    assert!(EnsembleActor::<Fixed>::new(&st, vec![]).is_err());
}
