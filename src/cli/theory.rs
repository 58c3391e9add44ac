//! `aggrevated theory gap`: the paper's Section 5 measured on the tree MDP: cumulative regret
//! of AggreVaTe-FTL, AggreVaTeD-WM, REINFORCE and UCB-Q against N and the depth K, with the
//! fitted slopes; writes gap.csv, gap.md and gap.png. `aggrevated theory api`: the
//! approximate-policy-improvement family (AggreVaTe, CPI, boosting, the natural gradient) on
//! the tree, J(pi_i) per iteration exact, and one greedy step over a weak expert.

use crate::theory::api::family::{self, ApiConfig};
use crate::theory::gap::{self, GapConfig};
use crate::theory::gap_report;
use crate::Result;
use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum TheoryCommand {
    /// Cumulative regret R_N of imitation (with a Q* oracle) and RL on depth-K trees; slopes of
    /// log R_N against log N and of R_N against S.
    Gap {
        /// Tree depths K (S = 2^K - 1 states), comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "2,4,6,8")]
        depths: Vec<usize>,
        /// Episodes N per run.
        #[arg(long, default_value_t = 20_000)]
        episodes: usize,
        /// Seeds (each seed: its own tree, oracle noise and learner randomness).
        #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
        seeds: Vec<u64>,
        /// The scale of the oracle's zero-mean Gaussian noise (0: exact Q*).
        #[arg(long, default_value_t = 0.0)]
        noise: f64,
        /// UCB-Q's bonus constant c (b_t = c sqrt(H^3 iota / t)).
        #[arg(long, default_value_t = 0.1)]
        ucb_bonus: f64,
        /// REINFORCE's learning rate.
        #[arg(long, default_value_t = 0.5)]
        reinforce_lr: f64,
        #[arg(long, default_value = "results/gap")]
        out: PathBuf,
        /// Print the slopes and the final regrets as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The approximate-policy-improvement family on the depth-K tree: J(pi_i) per iteration
    /// (exact, by DP) and the final gap J(pi_N) - J(pi*) of every member, and J of one greedy
    /// step over a weak expert.
    Api {
        /// The MDP (only `tree`).
        #[arg(long, default_value = "tree")]
        mdp: String,
        /// Tree depth K (S = 2^K - 1 states, K - 1 decisions).
        #[arg(long, default_value_t = 6)]
        depth: usize,
        /// Iterations N per member (one roll-in episode each).
        #[arg(long, default_value_t = 50)]
        iterations: usize,
        /// Seeds (each seed: its own tree and roll-outs).
        #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
        seeds: Vec<u64>,
        /// Advantages: `exact` (oracle / dynamic programming) or `mc` (roll-outs).
        #[arg(long, default_value = "exact")]
        estimator: String,
        /// Monte-Carlo roll-outs per action (mc members and the weak step's mc column).
        #[arg(long, default_value_t = 16)]
        rollouts: usize,
        /// The weak expert's probability of taking pi*'s action.
        #[arg(long, default_value_t = 0.6)]
        weak_p: f64,
        /// AggreVaTe's beta_0 (the expert's share of the first roll-in).
        #[arg(long, default_value_t = 0.5)]
        beta0: f64,
        /// AggreVaTe's beta decay: beta_i = beta0 * decay^i.
        #[arg(long, default_value_t = 0.5)]
        beta_decay: f64,
        /// The step of boosting and of the natural gradient.
        #[arg(long, default_value_t = 1.0)]
        eta: f64,
        /// CPI's fixed step in (0, 1]; without it eta_i = 1 / (i + 1).
        #[arg(long)]
        cpi_eta: Option<f64>,
        /// Print the configuration, every J(pi_i) and the weak steps as one JSON object.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(cmd: TheoryCommand) -> Result<()> {
    match cmd {
        TheoryCommand::Gap {
            depths,
            episodes,
            seeds,
            noise,
            ucb_bonus,
            reinforce_lr,
            out,
            json,
        } => {
            let cfg = GapConfig {
                depths,
                episodes,
                seeds,
                noise,
                ucb_bonus,
                reinforce_lr,
            };
            let t = std::time::Instant::now();
            let res = gap::run(&cfg)?;
            gap_report::write_all(&res, &out)?;
            let secs = t.elapsed().as_secs_f64();
            if json {
                let last: Vec<_> = res.bands.iter().filter(|b| b.n == episodes).collect();
                let v = serde_json::json!({
                    "config": res.config,
                    "slopes": res.slopes,
                    "final": last,
                    "seconds": secs,
                    "out": out,
                });
                outln!("{v}");
            } else {
                out!("{}", gap_report::markdown(&res));
                outln!(
                    "\nwrote {} (gap.csv, gap.md, gap.png) in {secs:.1} s",
                    out.display()
                );
            }
            Ok(())
        }
        TheoryCommand::Api {
            mdp,
            depth,
            iterations,
            seeds,
            estimator,
            rollouts,
            weak_p,
            beta0,
            beta_decay,
            eta,
            cpi_eta,
            json,
        } => {
            let cfg = ApiConfig {
                mdp,
                depth,
                iterations,
                seeds,
                estimator,
                rollouts,
                weak_p,
                beta0,
                beta_decay,
                eta,
                cpi_eta,
            };
            let t = std::time::Instant::now();
            let res = family::run(&cfg)?;
            let secs = t.elapsed().as_secs_f64();
            if json {
                let v = serde_json::json!({
                    "config": res.config,
                    "runs": res.runs,
                    "weak": res.weak,
                    "seconds": secs,
                });
                outln!("{v}");
            } else {
                out!("{}", family::markdown(&res));
                outln!("\n{secs:.2} s");
            }
            Ok(())
        }
    }
}
