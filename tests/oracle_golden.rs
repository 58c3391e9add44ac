//! Pinned zero-cost action sets and cost vectors along fixed transition sequences, under the
//! post-hoc root convention (spaCy's arc_eager tests in spirit).

use aggrevated::parsing::tree::DepTree;
use aggrevated::parsing::{ArcEager, Config, DynamicOracle, Guide, StaticOracle, Transition};
use Transition::{LeftArc as L, Reduce as D, RightArc as R, Shift as S};

fn tree(heads: &[usize]) -> DepTree {
    DepTree::new(heads.to_vec(), None).unwrap()
}

/// Walks `seq`; before each step checks the zero-cost set and the (shift, reduce, left,
/// right) costs, `None` marking an illegal kind.
fn walk(
    heads: &[usize],
    seq: &[Transition],
    expect: &[(&[Transition], [Option<u32>; 4])],
) -> DepTree {
    assert_eq!(seq.len(), expect.len());
    let system = ArcEager::unlabelled();
    let oracle = DynamicOracle::new(&system, &tree(heads)).unwrap();
    let mut c = Config::new(heads.len());
    for (step, (&t, (zero, costs))) in seq.iter().zip(expect).enumerate() {
        let got = oracle.costs(&c);
        let mut zero_got = got.zero_cost(&system);
        zero_got.sort();
        let mut zero_want = zero.to_vec();
        zero_want.sort();
        assert_eq!(zero_got, zero_want, "step {step}: zero-cost set, {c:?}");
        let kinds = [got.cost(S), got.cost(D), got.cost(L(0)), got.cost(R(0))];
        assert_eq!(
            &kinds, costs,
            "step {step}: costs (shift, reduce, left, right), {c:?}"
        );
        system.apply(&mut c, t).unwrap();
    }
    assert!(c.is_terminal());
    system.tree(&c).unwrap()
}

#[test]
fn x_plus_1() {
    // x + 1: "+" heads both operands and is the root.
    let heads = [2, 0, 2];
    let out = walk(
        &heads,
        &[S, L(0), S, R(0)],
        &[
            (&[S], [Some(0), None, None, None]),
            // s = x, b = +: LEFT-ARC builds x <- +; RIGHT-ARC would lose x <- + and the root.
            (&[L(0)], [Some(1), None, Some(0), Some(2)]),
            (&[S], [Some(0), None, None, None]),
            // s = +, b = 1: LEFT-ARC would give the root word a head and lose + -> 1.
            (&[R(0)], [Some(1), None, Some(2), Some(0)]),
        ],
    );
    assert_eq!(out.heads(), &heads);
}

#[test]
fn minus_3() {
    // - 3: a leading minus heads its operand.
    let heads = [0, 1];
    let out = walk(
        &heads,
        &[S, R(0)],
        &[
            (&[S], [Some(0), None, None, None]),
            (&[R(0)], [Some(1), None, Some(2), Some(0)]),
        ],
    );
    assert_eq!(out.heads(), &heads);
}

#[test]
fn x_plus_1_after_a_mistake() {
    // Shifting + over x loses x <- +; from there the best parse costs exactly that one arc,
    // and the oracle keeps + as the root and still builds + -> 1.
    let heads = [2, 0, 2];
    let out = walk(
        &heads,
        &[S, S, R(0)],
        &[
            (&[S], [Some(0), None, None, None]),
            (&[L(0)], [Some(1), None, Some(0), Some(2)]),
            // s = + (root word, no head), stack [x, +], b = 1.
            (&[R(0)], [Some(1), None, Some(2), Some(0)]),
        ],
    );
    assert_eq!(out.heads(), &[0, 0, 2]);
}

#[test]
fn boundary_cases_of_the_cost_rules() {
    let system = ArcEager::unlabelled();
    // b is a gold right dependent of s: LEFT-ARC loses s -> b (and s's own head if reachable).
    // Gold 1 -> 2, 1 root. After SHIFT: s = 1, b = 2.
    let o = DynamicOracle::new(&system, &tree(&[0, 1])).unwrap();
    let mut c = Config::new(2);
    system.apply(&mut c, S).unwrap();
    assert_eq!(o.costs(&c).cost(L(0)), Some(2));

    // Gold heads [3, 1, 0]: 1 <- 3, 2 <- 1, 3 root. After SHIFT, RIGHT-ARC (1 -> 2, gold):
    // stack [1, 2], b = 3, and b's gold dependent 1 waits headless below s.
    let o = DynamicOracle::new(&system, &tree(&[3, 1, 0])).unwrap();
    let mut c = Config::new(3);
    system.apply(&mut c, S).unwrap();
    system.apply(&mut c, R(0)).unwrap();
    assert_eq!(o.lost(&c), 0);
    let costs = o.costs(&c);
    assert_eq!(costs.cost(R(0)), Some(2), "3's root arc and 1 <- 3 lost");
    assert_eq!(costs.cost(D), Some(0), "reduce 2, then build 1 <- 3");
    assert_eq!(costs.cost(S), Some(1), "1 <- 3 lost");
    assert_eq!(costs.cost(L(0)), None, "2 has a head");

    // s is a gold left dependent of b but already has a wrong head: that arc is lost already
    // and RIGHT-ARC must not count it again. Gold [3, 3, 0]; SHIFT, RIGHT-ARC (1 -> 2, wrong).
    let o = DynamicOracle::new(&system, &tree(&[3, 3, 0])).unwrap();
    let mut c = Config::new(3);
    system.apply(&mut c, S).unwrap();
    system.apply(&mut c, R(0)).unwrap();
    assert_eq!(o.lost(&c), 1);
    let costs = o.costs(&c);
    assert_eq!(
        costs.cost(R(0)),
        Some(2),
        "root arc of 3 and 1 <- 3, not 2 <- 3 again"
    );
    assert_eq!(costs.cost(S), Some(1));
    assert_eq!(costs.cost(D), Some(0));
}

#[test]
fn labelled_costs_pick_the_gold_label() {
    let gold = DepTree::new(
        vec![2, 0, 2],
        Some(vec!["arg".into(), "ROOT".into(), "arg".into()]),
    )
    .unwrap();
    let system = ArcEager::labelled(["arg", "juxt"], "ROOT");
    let arg = system.label_id("arg").unwrap();
    let juxt = system.label_id("juxt").unwrap();
    let oracle = DynamicOracle::new(&system, &gold).unwrap();
    let mut c = Config::new(3);
    system.apply(&mut c, S).unwrap();
    let costs = oracle.costs(&c);
    assert_eq!(costs.zero_cost(&system), vec![L(arg)]);
    assert_eq!(costs.cost(L(juxt)), Some(1));
    let mut dense = vec![0f32; system.num_actions()];
    costs.fill(&system, &mut dense);
    assert_eq!(dense[system.action_index(L(arg))], 0.0);
    assert_eq!(dense[system.action_index(L(juxt))], 1.0);
    assert_eq!(dense[system.action_index(D)], f32::INFINITY);
    // Both oracles, through the one parser loop, rebuild the labelled tree.
    let mut dynamic = oracle.clone();
    assert_eq!(system.parse(3, &mut dynamic).unwrap(), gold);
    let mut fixed = StaticOracle::new(&system, &gold).unwrap();
    assert_eq!(system.parse(3, &mut fixed).unwrap(), gold);
    let mut c = Config::new(3);
    assert_eq!(fixed.choose(&system, &c).unwrap(), S);
    system.apply(&mut c, S).unwrap();
    assert_eq!(fixed.choose(&system, &c).unwrap(), L(arg));
}

#[test]
fn non_projective_gold_is_refused() {
    let system = ArcEager::unlabelled();
    let e = DynamicOracle::new(&system, &tree(&[2, 0, 1]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("projective"), "{e}");
    assert!(
        system.apply(&mut Config::new(2), D).is_err(),
        "REDUCE on an empty stack"
    );
}
