//! Exhaustive check of the dynamic oracle: for every projective tree up to 7 tokens and every
//! configuration reachable by any legal transition sequence, the exact Q*(c, a) found by
//! searching all completions equals lost(c) + cost(c, a), and some legal action costs 0.
//!
//! The configurations reachable for `n` tokens do not depend on the gold tree, so the state
//! graph is built once per `n`; each tree then needs one backward pass over it.

use aggrevated::parsing::tree::{DepTree, Roots};
use aggrevated::parsing::{ArcEager, Config, DynamicOracle, Kind, Transition};
use std::collections::HashMap;

struct StateGraph {
    states: Vec<Config>,
    /// (transition, successor) per state; empty for terminal states.
    edges: Vec<Vec<(Transition, usize)>>,
}

/// Every configuration reachable from the initial one, in breadth-first order. Each
/// transition raises `2 * front - stack length` by one, so this order is topological.
fn state_graph(system: &ArcEager, n: usize) -> StateGraph {
    let mut index: HashMap<Config, usize> = HashMap::new();
    let mut states = vec![Config::new(n)];
    index.insert(states[0].clone(), 0);
    let mut edges = Vec::new();
    let mut i = 0;
    while i < states.len() {
        let c = states[i].clone();
        let mut out = Vec::new();
        for a in 0..system.num_actions() {
            let t = system.transition(a).unwrap();
            if !system.is_legal(&c, t) {
                continue;
            }
            let mut next = c.clone();
            system.apply(&mut next, t).unwrap();
            let j = *index.entry(next.clone()).or_insert_with(|| {
                states.push(next);
                states.len() - 1
            });
            out.push((t, j));
        }
        edges.push(out);
        i += 1;
    }
    StateGraph { states, edges }
}

/// All head vectors over `n` tokens that form a projective tree.
fn projective_trees(n: usize, roots: Roots) -> Vec<DepTree> {
    let mut out = Vec::new();
    let mut heads = vec![0usize; n];
    loop {
        if let Ok(t) = DepTree::with_roots(heads.clone(), None, roots) {
            if t.is_projective() {
                out.push(t);
            }
        }
        // Next head vector in base n + 1.
        let mut k = 0;
        while k < n {
            heads[k] += 1;
            if heads[k] <= n {
                break;
            }
            heads[k] = 0;
            k += 1;
        }
        if k == n {
            return out;
        }
    }
}

fn with_labels(t: &DepTree, labels: Vec<String>) -> DepTree {
    DepTree::with_roots(t.heads().to_vec(), Some(labels), Roots::Multiple).unwrap()
}

/// Loss of a finished parse: tokens whose head, or label in a labelled system, is wrong.
fn final_loss(system: &ArcEager, c: &Config, gold: &DepTree) -> u32 {
    let tree = system.tree(c).unwrap();
    (1..=gold.len())
        .filter(|&d| {
            tree.head(d) != gold.head(d) || (system.is_labelled() && tree.label(d) != gold.label(d))
        })
        .count() as u32
}

/// Checks one gold tree against the exhaustive search; returns the number of (state, action)
/// pairs checked.
fn check_tree(system: &ArcEager, g: &StateGraph, gold: &DepTree) -> usize {
    let oracle = DynamicOracle::new(system, gold).unwrap();
    let mut best = vec![0u32; g.states.len()];
    let mut checked = 0;
    for i in (0..g.states.len()).rev() {
        let c = &g.states[i];
        if g.edges[i].is_empty() {
            assert!(c.is_terminal());
            best[i] = final_loss(system, c, gold);
            assert_eq!(
                oracle.lost(c),
                best[i],
                "gold {gold}: lost != loss at the end, {c:?}"
            );
            continue;
        }
        let costs = oracle.costs(c);
        let lost = oracle.lost(c);
        let mut min_q = u32::MAX;
        for &(t, j) in &g.edges[i] {
            let q = best[j];
            let cost = costs
                .cost(t)
                .unwrap_or_else(|| panic!("legal {t:?} reported illegal in {c:?}"));
            assert_eq!(
                q,
                lost + cost,
                "gold {gold}: Q*({t:?}) = {q} but lost {lost} + cost {cost} in {c:?}"
            );
            min_q = min_q.min(q);
            checked += 1;
        }
        // Every illegal kind must be reported illegal.
        let legal = system.legal(c);
        for k in [Kind::Shift, Kind::Reduce, Kind::LeftArc, Kind::RightArc] {
            assert_eq!(
                legal.allows(k),
                costs.kind_cost(k) != u32::MAX,
                "{k:?} in {c:?}"
            );
        }
        assert_eq!(costs.min(), 0, "gold {gold}: no zero-cost action in {c:?}");
        assert_eq!(
            min_q, lost,
            "gold {gold}: best completion loses more than lost(c)"
        );
        best[i] = min_q;
    }
    // Only a gold root arc labelled other than the root label is out of reach from the start.
    let unreachable = (1..=gold.len())
        .filter(|&d| gold.head(d) == 0 && system.is_labelled() && gold.label(d) != Some("root"))
        .count() as u32;
    assert_eq!(
        best[0], unreachable,
        "gold {gold}: best parse from the start"
    );
    checked
}

fn run_parallel(system: &ArcEager, g: &StateGraph, trees: &[DepTree]) -> usize {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(4);
    let chunk = trees.len().div_ceil(threads).max(1);
    std::thread::scope(|scope| {
        let handles: Vec<_> = trees
            .chunks(chunk)
            .map(|part| {
                scope.spawn(move || part.iter().map(|t| check_tree(system, g, t)).sum::<usize>())
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).sum()
    })
}

#[test]
fn unlabelled_single_root_exhaustive_up_to_7_tokens() {
    let system = ArcEager::unlabelled();
    // Projective single-rooted trees over n tokens: 1, 2, 7, 30, 143, 728, 3876 (A006013).
    let expected_trees = [1, 2, 7, 30, 143, 728, 3876];
    for n in 1..=7 {
        let trees = projective_trees(n, Roots::Single);
        assert_eq!(
            trees.len(),
            expected_trees[n - 1],
            "projective trees of {n} tokens"
        );
        let g = state_graph(&system, n);
        let checked = run_parallel(&system, &g, &trees);
        println!(
            "n={n}: {} trees, {} configurations, {checked} (configuration, action) pairs checked",
            trees.len(),
            g.states.len()
        );
    }
}

#[test]
fn unlabelled_multi_root_exhaustive_up_to_6_tokens() {
    let system = ArcEager::unlabelled();
    for n in 1..=6 {
        let trees: Vec<DepTree> = projective_trees(n, Roots::Multiple)
            .into_iter()
            .filter(|t| t.roots().len() > 1)
            .collect();
        let g = state_graph(&system, n);
        let checked = run_parallel(&system, &g, &trees);
        println!(
            "n={n}: {} multi-rooted trees, {checked} pairs checked",
            trees.len()
        );
    }
}

#[test]
fn labelled_exhaustive_up_to_4_tokens() {
    // Two arc labels besides the root label; the gold root word carries either the root label
    // or another one (then its arc is lost from the start under post-hoc attachment).
    let system = ArcEager::labelled(["a", "b"], "root");
    let names = ["a", "b"];
    for n in 1..=4 {
        let g = state_graph(&system, n);
        let mut trees = Vec::new();
        for t in projective_trees(n, Roots::Single) {
            for code in 0..(1usize << n) {
                let labels = (1..=n)
                    .map(|d| {
                        let bit = (code >> (d - 1)) & 1;
                        if t.head(d) == 0 && bit == 0 {
                            "root".to_string()
                        } else {
                            names[bit].to_string()
                        }
                    })
                    .collect();
                trees.push(with_labels(&t, labels));
            }
        }
        let checked = run_parallel(&system, &g, &trees);
        println!(
            "n={n}: {} labelled trees, {} configurations, {checked} pairs checked",
            trees.len(),
            g.states.len()
        );
    }
}
