//! Pseudo-projective relations in the labelled parsing task: a lifted relation the system
//! does not list (crohme-all's fixed relation list) and one it lists (a treebank's).

use aggrevated::imitation::task::prelude::*;
use aggrevated::parsing::tree::DepTree;
use aggrevated::parsing::{ArcEager, FeatureSet, ParseInstance, ParsingTask};
use ndarray::Array2;

/// A non-projective labelled tree: 1 <- 3 crosses 2's arc from the root (heads [3, 0, 2]).
fn non_projective(labels: [&str; 3]) -> ParseInstance {
    let appearance = Array2::from_shape_fn((3, 2), |(i, j)| (i + j) as f32);
    let labels = labels.iter().map(|l| l.to_string()).collect();
    let gold = DepTree::new(vec![3, 0, 2], Some(labels)).unwrap();
    assert!(!gold.is_projective());
    ParseInstance::new("np", appearance, None, gold).unwrap()
}

#[test]
fn a_lifted_relation_the_system_lacks_reads_as_its_own_and_one_it_lists_is_lowered() {
    let set = FeatureSet {
        labels: true,
        ..FeatureSet::paper_mlp()
    };
    // Without `nmod||obj` (crohme-all's fixed relation list): the task builds, the expert
    // reaches the lifted tree (the arc from the grandparent, its own relation).
    let plain = ArcEager::labelled(["nmod", "obj", "root"], "root");
    let t = ParsingTask::new(plain, vec![non_projective(["nmod", "root", "obj"])], set).unwrap();
    let mut s = t.reset(0, 0);
    while !t.is_done(&s) {
        let a = t.expert_action(&s);
        t.step(&mut s, a).unwrap();
    }
    let tree = t.tree(&s).unwrap();
    assert_eq!(tree.heads(), &[2, 0, 2]);
    assert_eq!(tree.label(1), Some("nmod"));
    // With it (a treebank's system over its lifted training trees): the parse is lowered.
    let lifting = ArcEager::labelled(["nmod", "nmod||obj", "obj", "root"], "root");
    let t = ParsingTask::new(lifting, vec![non_projective(["nmod", "root", "obj"])], set).unwrap();
    let mut s = t.reset(0, 0);
    while !t.is_done(&s) {
        let a = t.expert_action(&s);
        t.step(&mut s, a).unwrap();
    }
    let tree = t.tree(&s).unwrap();
    assert_eq!(tree.heads(), &[3, 0, 2]);
    assert_eq!(tree.label(1), Some("nmod"));
}
