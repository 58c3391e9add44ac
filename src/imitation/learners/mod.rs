//! The learners, one file each: AggreVaTeD (regular and natural), behaviour cloning (SL),
//! SL then REINFORCE, REINFORCE, TNPG, DAgger, AggreVaTe, CPI, policy boosting and the compatible-feature natural gradient; [`build`] makes the one a config names.

pub mod aggregation;
pub mod aggrevated;
pub mod boosting;
pub mod cpi;
pub(crate) mod natural_step;
pub mod npg;
pub mod reinforce;
pub mod returns;
pub mod sampled;
pub mod sl;
pub mod sl_rl;
mod slots;
pub mod tnpg;

use super::config::AlgoConfig;
use super::learner::Learner;
use super::task::Task;
use crate::error::Result;
use aggregation::{Aggregation, Label};

/// The learner of `algo` for a policy of `d` parameters; `None` for the random baseline,
/// which never trains.
pub fn build<T: Task>(algo: &AlgoConfig, d: usize) -> Result<Option<Box<dyn Learner<T>>>> {
    Ok(match algo {
        AlgoConfig::Aggrevated(s) => Some(Box::new(aggrevated::AggreVaTeD::regular(s, d)?)),
        AlgoConfig::AggrevatedNatural(s) => Some(Box::new(aggrevated::AggreVaTeD::natural(s, d)?)),
        AlgoConfig::Sl(s) => Some(Box::new(sl::Sl::new(s, d)?)),
        AlgoConfig::SlRl(s) => Some(Box::new(sl_rl::SlThenRl::new(s, d)?)),
        AlgoConfig::Rl(s) => Some(Box::new(reinforce::Reinforce::new(s, d)?)),
        AlgoConfig::Tnpg(s) => Some(Box::new(tnpg::Tnpg::new(s)?)),
        AlgoConfig::Dagger(s) => Some(Box::new(Aggregation::new(s, d, Label::ExpertAction)?)),
        AlgoConfig::Aggrevate(s) => {
            let (shared, entropy) = s.parts();
            let label = Label::CostToGo {
                entropy: entropy as f32,
            };
            Some(Box::new(Aggregation::new(&shared, d, label)?))
        }
        AlgoConfig::Cpi(s) => Some(Box::new(cpi::Cpi::new(s)?)),
        AlgoConfig::Boosting(s) => Some(Box::new(boosting::Boosting::new(s)?)),
        AlgoConfig::Npg(s) => Some(Box::new(npg::Npg::new(s)?)),
        AlgoConfig::Random(_) => None,
    })
}
