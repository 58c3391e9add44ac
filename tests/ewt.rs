//! UD English-EWT: reader counts, byte-identical writing, and oracle round trips on every
//! projective tree. Skips with a message when `../shared/data` is absent.

use aggrevated::parsing::check::oracle_check;
use aggrevated::parsing::conllu;
use aggrevated::parsing::tree::{DepTree, Roots};
use aggrevated::parsing::{ArcEager, Config, DynamicOracle, StaticOracle};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::path::PathBuf;

fn ewt(split: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/ud/UD_English-EWT")
        .join(format!("en_ewt-ud-{split}.conllu"));
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "skipped: {} not found (UD English-EWT lives in ../shared/data)",
            p.display()
        );
        None
    }
}

#[test]
fn counts_and_byte_identical_round_trip() {
    for (split, sentences, tokens, crossing) in [
        ("train", 12_544, 204_577, 280),
        ("dev", 2_001, 25_147, 31),
        ("test", 2_077, 25_094, 26),
    ] {
        let Some(path) = ewt(split) else { return };
        let text = std::fs::read_to_string(&path).unwrap();
        let s = conllu::read_file(&path).unwrap();
        assert_eq!(s.len(), sentences, "{split} sentences");
        assert_eq!(
            s.iter().map(|x| x.len()).sum::<usize>(),
            tokens,
            "{split} tokens"
        );
        let trees: Vec<DepTree> = s
            .iter()
            .map(|x| x.tree(split, Roots::Single).unwrap())
            .collect();
        let non_projective = trees.iter().filter(|t| t.has_crossing_arcs()).count();
        assert_eq!(
            non_projective, crossing,
            "{split} non-projective (crossing arcs)"
        );
        assert!(
            conllu::to_string(&s) == text,
            "{split}: writing what was read changes the file"
        );
    }
}

#[test]
fn oracles_rebuild_every_projective_train_tree() {
    let Some(path) = ewt("train") else { return };
    let s = conllu::read_file(&path).unwrap();
    let golds: Vec<DepTree> = s
        .iter()
        .map(|x| x.tree("train", Roots::Single).unwrap())
        .collect();
    let projective: Vec<&DepTree> = golds.iter().filter(|t| t.is_projective()).collect();
    assert_eq!(projective.len(), 12_544 - 288);
    let system = ArcEager::for_trees(projective.iter().copied());
    let mut rng = StdRng::seed_from_u64(7);
    for gold in projective {
        let n = gold.len();
        let mut fixed = StaticOracle::new(&system, gold).unwrap();
        assert_eq!(&system.parse(n, &mut fixed).unwrap(), gold);
        let mut greedy = DynamicOracle::new(&system, gold).unwrap();
        assert_eq!(&system.parse(n, &mut greedy).unwrap(), gold);
        // Any walk over zero-cost actions, not only the greedy order, rebuilds the tree.
        let oracle = DynamicOracle::new(&system, gold).unwrap();
        let mut c = Config::new(n);
        while !c.is_terminal() {
            let zero = oracle.costs(&c).zero_cost(&system);
            let t = zero[rng.random_range(0..zero.len())];
            system.apply(&mut c, t).unwrap();
        }
        assert_eq!(&system.tree(&c).unwrap(), gold);
    }
}

#[test]
fn oracle_check_passes_on_every_split() {
    for split in ["train", "dev", "test"] {
        let Some(path) = ewt(split) else { return };
        let s = conllu::read_file(&path).unwrap();
        let r = oracle_check(&s, split, 3, 0.3).unwrap();
        assert!(r.passed(), "{split}: {r:?}");
        assert_eq!(r.oracle_uas_projective, 1.0);
        assert_eq!(r.exploration_mismatches, 0);
        // Lifting then lowering restores nearly all non-projective trees of EWT.
        assert!(
            r.sentences - r.lift_lower_restored <= r.non_projective_rooted / 10,
            "{split}: {r:?}"
        );
        assert!(r.oracle_uas_all > 0.9998, "{split}: {r:?}");
    }
}
