//! The paper's Table 1 (Sun et al., ICML 2017, handwritten algebra, arc-eager, test UAS) and the
//! orderings between its rows that a reproduction should keep.

use crate::imitation::Algo;

/// The paper's test UAS for an algorithm and policy, where the paper reports one. The paper's
/// LSTM policy is our `seq2seq`, its NN our `mlp`; its DAgger row is read as the LSTM one, and
/// random (policy-free) is given for every policy. Our `bilstm` (the LSTM policy with a
/// bidirectional encoder read at the items) is set against the paper's LSTM.
pub fn paper_uas(algo: Algo, policy: &str) -> Option<f64> {
    let policy = if policy == "bilstm" {
        "seq2seq"
    } else {
        policy
    };
    match (algo, policy) {
        (Algo::Aggrevated, "seq2seq") => Some(0.924),
        (Algo::Aggrevated, "mlp") => Some(0.851),
        (Algo::AggrevatedNatural, "seq2seq") => Some(0.915),
        (Algo::AggrevatedNatural, "mlp") => Some(0.800),
        (Algo::SlRl, "seq2seq") => Some(0.826),
        (Algo::Dagger, "seq2seq") => Some(0.832),
        (Algo::Sl, "seq2seq") => Some(0.813),
        (Algo::Sl, "mlp") => Some(0.325),
        (Algo::Rl, "seq2seq") => Some(0.256),
        (Algo::Random, _) => Some(0.150),
        _ => None,
    }
}

/// The row order of the tables: the paper's column order, then policy.
pub fn algo_rank(algo: Algo) -> usize {
    match algo {
        Algo::Aggrevated => 0,
        Algo::AggrevatedNatural => 1,
        Algo::SlRl => 2,
        Algo::Rl => 3,
        Algo::Tnpg => 4,
        Algo::Dagger => 5,
        Algo::Sl => 6,
        Algo::Random => 7,
    }
}

pub fn policy_rank(policy: &str) -> usize {
    match policy {
        "seq2seq" => 0,
        "bilstm" => 1,
        "mlp" => 2,
        _ => 3,
    }
}

/// How the tables name an algorithm.
pub fn algo_label(algo: Algo) -> &'static str {
    match algo {
        Algo::Aggrevated => "AggreVaTeD (regular)",
        Algo::AggrevatedNatural => "AggreVaTeD (natural)",
        Algo::SlRl => "SL-RL",
        Algo::Rl => "RL",
        Algo::Tnpg => "TNPG",
        Algo::Dagger => "DAgger",
        Algo::Sl => "SL",
        Algo::Random => "random",
    }
}

/// "Row `higher` beats row `lower`", as the paper's Table 1 has it: (algo, policy) pairs.
pub type Claim = ((Algo, &'static str), (Algo, &'static str));

pub const ORDER_CLAIMS: [Claim; 8] = [
    ((Algo::Aggrevated, "seq2seq"), (Algo::Dagger, "seq2seq")),
    ((Algo::Dagger, "seq2seq"), (Algo::Sl, "seq2seq")),
    ((Algo::SlRl, "seq2seq"), (Algo::Sl, "seq2seq")),
    ((Algo::Sl, "seq2seq"), (Algo::Rl, "seq2seq")),
    ((Algo::Rl, "seq2seq"), (Algo::Random, "seq2seq")),
    ((Algo::Aggrevated, "seq2seq"), (Algo::Aggrevated, "mlp")),
    (
        (Algo::AggrevatedNatural, "seq2seq"),
        (Algo::AggrevatedNatural, "mlp"),
    ),
    ((Algo::Sl, "seq2seq"), (Algo::Sl, "mlp")),
];

/// Claims of ours beside the paper's: the bilstm policy (beyond the paper) against the paper's
/// seq2seq, each trained by regular AggreVaTeD.
pub const BEYOND_CLAIMS: [Claim; 1] =
    [((Algo::Aggrevated, "bilstm"), (Algo::Aggrevated, "seq2seq"))];
