//! Small parsing tasks shared by the learner tests.

use aggrevated::parsing::tree::DepTree;
use aggrevated::parsing::ArcEager;
use aggrevated::parsing::{FeatureSet, ParseInstance, ParsingTask};
use ndarray::Array2;

/// Four short gold trees (heads of positions 1..=n, 0 the root).
pub const TREES: [&[usize]; 4] = [&[2, 0, 2], &[0, 1], &[2, 4, 2, 0, 4], &[3, 3, 0, 5, 3, 5]];

/// A parsing task over `trees` whose `dim`-wide appearance features are distinct small integers.
pub fn parsing_task(features: FeatureSet, dim: usize, trees: &[&[usize]]) -> ParsingTask {
    let inst = trees
        .iter()
        .enumerate()
        .map(|(k, h)| {
            let n = h.len();
            let a = Array2::from_shape_fn((n, dim), |(i, j)| (k + i + j) as f32);
            ParseInstance::new(
                format!("s{k}"),
                a,
                None,
                DepTree::new(h.to_vec(), None).unwrap(),
            )
            .unwrap()
        })
        .collect();
    ParsingTask::new(ArcEager::unlabelled(), inst, features).unwrap()
}
