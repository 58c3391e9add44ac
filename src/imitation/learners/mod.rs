//! The learners, one file each: AggreVaTeD (regular and natural), behaviour cloning (SL),
//! DAgger and REINFORCE.

pub mod aggrevated;
pub mod dagger;
pub mod reinforce;
pub mod sl;
