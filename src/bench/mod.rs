//! Speed benchmarks behind `aggrevated bench`.

pub mod nn;
