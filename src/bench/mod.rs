//! The speed benchmarks behind `aggrevated bench`, all in one place: the neural core ([`nn`]),
//! the control environments ([`envs`]), the algebra features and the recognition baselines
//! ([`algebra`]), parsing end to end ([`parse`]), and our side of the comparison with a PyTorch
//! reference ([`reference`]). The commands only parse flags and print.

pub mod algebra;
pub mod envs;
pub mod nn;
pub mod parse;
pub mod reference;
pub mod treebank;
