//! Pseudo-projective lifting on seeded random trees: the result is always projective, leaves
//! projective trees alone, only moves arcs up to ancestors, and lowering undoes single lifts.

use aggrevated::parsing::tree::{base_label, DepTree};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// A random tree (token order shuffled, each token attached to an earlier one), one label per
/// token.
fn random_tree(rng: &mut StdRng, n: usize) -> DepTree {
    let mut order: Vec<usize> = (1..=n).collect();
    for i in (1..n).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    let mut heads = vec![0; n];
    for i in 1..n {
        heads[order[i] - 1] = order[rng.random_range(0..i)];
    }
    let labels = (1..=n).map(|d| format!("l{}", d)).collect();
    DepTree::new(heads, Some(labels)).unwrap()
}

#[test]
fn lifting_random_trees() {
    let mut rng = StdRng::seed_from_u64(2024);
    let (mut non_projective, mut restored) = (0, 0);
    for _ in 0..5000 {
        let n = rng.random_range(1..=12);
        let t = random_tree(&mut rng, n);
        let lifted = t.lift();
        assert!(lifted.is_projective(), "{t} lifted to {lifted}");
        if t.is_projective() {
            assert_eq!(lifted, t);
            continue;
        }
        non_projective += 1;
        for d in 1..=n {
            // A lifted arc hangs from an ancestor of its original head and carries the mark.
            assert!(t.dominates(lifted.head(d), t.head(d)), "{t} -> {lifted}");
            let moved = lifted.head(d) != t.head(d);
            assert_eq!(
                moved,
                lifted.label(d).unwrap().contains("||"),
                "{t} -> {lifted}"
            );
            assert_eq!(base_label(lifted.label(d).unwrap()), t.label(d).unwrap());
        }
        let lowered = lifted.lower();
        assert_eq!(lowered.labels(), t.labels(), "lowering removes every mark");
        restored += (lowered == t) as usize;
    }
    println!("{non_projective} non-projective random trees, {restored} restored exactly by lower");
    assert!(non_projective > 1000);
    // Labels are unique here, so only the order of nested lifts can defeat the head encoding
    // (measured: 3346 of 3367 with this seed). With few labels, lowering can stop at a wrong
    // token of the right label; on EWT it restores all but 17 of 12,544 trees (tests/ewt.rs).
    assert!(
        restored as f64 >= 0.99 * non_projective as f64,
        "{restored} of {non_projective}"
    );
}
