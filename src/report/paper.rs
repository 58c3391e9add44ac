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
        Algo::Aggrevate => 6,
        Algo::Cpi => 7,
        Algo::Boosting => 8,
        Algo::Npg => 9,
        Algo::Sl => 10,
        Algo::Random => 11,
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
        Algo::Aggrevate => "AggreVaTe",
        Algo::Cpi => "CPI",
        Algo::Boosting => "boosting",
        Algo::Npg => "NPG (compatible)",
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

/// One of the paper's Figure 2 claims about AggreVaTeD on a control task: its return against the
/// expert's, as (R − R*) / |R*| ([`super::figure2::curves::relative_to_expert`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlClaim {
    pub env: &'static str,
    pub text: &'static str,
    pub relative: f64,
}

/// The paper's Figure 2 (Sec. 6.1): AggreVaTeD against the DQN and TRPO experts.
pub const FIGURE2_CLAIMS: [ControlClaim; 5] = [
    ControlClaim {
        env: "CartPole-v1",
        text: "AggreVaTeD beats the expert by 25%",
        relative: 0.25,
    },
    ControlClaim {
        env: "Acrobot-v1",
        text: "AggreVaTeD beats the expert by 5.8%",
        relative: 0.058,
    },
    ControlClaim {
        env: "Acrobot-POMDP",
        text: "AggreVaTeD reaches 92% of the expert",
        relative: -0.08,
    },
    ControlClaim {
        env: "Hopper",
        text: "AggreVaTeD reaches 97% of the expert",
        relative: -0.03,
    },
    ControlClaim {
        env: "Walker",
        text: "AggreVaTeD beats the expert by 13.7%",
        relative: 0.137,
    },
];

/// The paper's claim on every control task, beside the returns.
pub const FIGURE2_SPEED_CLAIM: &str = "AggreVaTeD learns far faster than REINFORCE and TNPG";

/// How Figure 2 names an algorithm (its REINFORCE is our `rl`).
pub fn control_label(algo: Algo) -> &'static str {
    match algo {
        Algo::Rl => "REINFORCE",
        other => algo_label(other),
    }
}
