//! Learned embedding tables in front of an encoder: the leading values of each input-sequence
//! element are integer ids (stored as floats: a word id, hashed prefix and suffix ids, a shape
//! id, ...), each looked up in its own table; the element's other values pass through as they
//! are. The seq2seq policy ([`super::seq2seq`]) reads text this way.

use ndarray::{s, Array3, ArrayView3, Axis};
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::params::{Block, GradOp, Layout};
use super::real::Real;
use crate::{Error, Result};

/// The tables, in the order of the id columns they read.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EmbeddingConfig {
    pub tables: Vec<TableConfig>,
}

/// One table: `rows` ids, each a vector of width `dim`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TableConfig {
    pub name: String,
    pub rows: usize,
    pub dim: usize,
}

impl EmbeddingConfig {
    /// Error unless every table has a distinct non-empty name and positive sizes whose
    /// product fits (a model file's dimensions are read from disk).
    pub fn validate(&self) -> Result<()> {
        if self.tables.is_empty() {
            return Err(Error::invalid("an embedding needs at least one table"));
        }
        // A set: a model file read from disk may list many tables.
        let mut names = std::collections::HashSet::new();
        for (i, t) in self.tables.iter().enumerate() {
            if t.name.is_empty() {
                return Err(Error::invalid(format!("embedding table {i} has no name")));
            }
            if !names.insert(&t.name) {
                return Err(Error::invalid(format!(
                    "embedding table name `{}` is used twice",
                    t.name
                )));
            }
            if t.rows == 0 || t.dim == 0 {
                return Err(Error::invalid(format!(
                    "embedding table `{}` must have positive rows and dim, has {} x {}",
                    t.name, t.rows, t.dim
                )));
            }
        }
        let total = self.tables.iter().try_fold(0usize, |acc, t| {
            t.rows.checked_mul(t.dim).and_then(|n| acc.checked_add(n))
        });
        if total.is_none() {
            return Err(Error::invalid("embedding tables are too large"));
        }
        Ok(())
    }

    /// Width of the looked-up vectors of one element: the sum of the tables' dims.
    pub fn embedded_width(&self) -> usize {
        self.tables.iter().map(|t| t.dim).sum()
    }
}

/// The tables as blocks `emb_<name>` (`rows x dim`) of a policy's parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Embedding {
    pub config: EmbeddingConfig,
    pub blocks: Vec<Block>,
}

/// A batch's encoder input and the ids it was looked up from, kept for the backward pass.
#[derive(Debug, Clone)]
pub(crate) struct Embedded<F> {
    /// `(T, B, embedded_width + context_dim - k)`, zero at padded steps.
    pub input: Array3<F>,
    /// `(T, B, k)`, 0 at padded steps.
    pub ids: Array3<usize>,
}

impl Embedding {
    /// Validates `config` and adds one block per table.
    pub fn new(layout: &mut Layout, config: &EmbeddingConfig) -> Result<Self> {
        config.validate()?;
        let blocks = config
            .tables
            .iter()
            .map(|t| layout.add(format!("emb_{}", t.name), t.rows, t.dim))
            .collect();
        Ok(Embedding {
            config: config.clone(),
            blocks,
        })
    }

    /// The number of leading id columns.
    pub fn ids(&self) -> usize {
        self.blocks.len()
    }

    pub fn embedded_width(&self) -> usize {
        self.config.embedded_width()
    }

    /// The encoder's input width for raw elements of width `context_dim` (`>= ids()`).
    pub fn output_width(&self, context_dim: usize) -> usize {
        self.embedded_width() + context_dim.saturating_sub(self.ids())
    }

    /// Entries N(0, 1/dim): each vector's expected squared norm is 1 whatever its width, so a
    /// table enters the encoder at the scale of one unit feature and dims can change freely.
    pub fn init<F: Real>(&self, flat: &mut [F], rng: &mut StdRng) {
        for b in &self.blocks {
            let sd = 1.0 / (b.cols as f64).sqrt();
            for v in b.slice_mut(flat) {
                let z: f64 = StandardNormal.sample(rng);
                *v = F::c(sd * z);
            }
        }
    }

    /// The encoder input of `seq` `(T, B, context_dim)`: per element, each table's row at its
    /// id, then the other `context_dim - k` values unchanged; padded steps
    /// (`t >= lengths[b]`) are zero. A value that is not an id of its table is an error.
    pub fn lookup<F: Real>(
        &self,
        params: &[F],
        seq: ArrayView3<F>,
        lengths: &[usize],
    ) -> Result<Array3<F>> {
        self.embed(params, seq, lengths).map(|e| e.input)
    }

    /// [`Self::lookup`] and the ids read.
    pub(crate) fn embed<F: Real>(
        &self,
        params: &[F],
        seq: ArrayView3<F>,
        lengths: &[usize],
    ) -> Result<Embedded<F>> {
        let (t_max, b, w) = seq.dim();
        let k = self.ids();
        if w < k || lengths.len() != b {
            return Err(Error::invalid(format!(
                "embedding input has {b} sequences of width {w}, expected {} lengths and \
                 width at least {k}",
                lengths.len()
            )));
        }
        if self
            .blocks
            .iter()
            .any(|blk| blk.offset + blk.len() > params.len())
        {
            return Err(Error::invalid(format!(
                "parameter vector of {} entries is too short for the embedding tables",
                params.len()
            )));
        }
        let e = self.embedded_width();
        let mut input = Array3::zeros((t_max, b, e + w - k));
        let mut ids = Array3::zeros((t_max, b, k));
        let tables: Vec<_> = self.blocks.iter().map(|blk| blk.view(params)).collect();
        for (r, &len) in lengths.iter().enumerate() {
            for t in 0..len.min(t_max) {
                let mut col = 0;
                for (j, (table, cfg)) in tables.iter().zip(&self.config.tables).enumerate() {
                    let v = seq[[t, r, j]].f64();
                    if !(v >= 0.0 && v.fract() == 0.0 && v < cfg.rows as f64) {
                        return Err(Error::invalid(format!(
                            "embedding table `{}`: value {v} of episode {r} at step {t} is not \
                             an id in 0..{}",
                            cfg.name, cfg.rows
                        )));
                    }
                    let id = v as usize;
                    ids[[t, r, j]] = id;
                    input
                        .slice_mut(s![t, r, col..col + cfg.dim])
                        .assign(&table.row(id));
                    col += cfg.dim;
                }
                input
                    .slice_mut(s![t, r, e..])
                    .assign(&seq.slice(s![t, r, k..]));
            }
        }
        Ok(Embedded { input, ids })
    }

    /// The tables' gradient ops from `dx` `(T, B, >= embedded_width)`, the gradient of the
    /// encoder input whose leading columns are the looked-up vectors.
    pub(crate) fn grad_ops<'a, F: Real>(
        &'a self,
        embedded: &'a Embedded<F>,
        dx: ArrayView3<'a, F>,
        lengths: &'a [usize],
        ops: &mut Vec<GradOp<'a, F>>,
    ) {
        let mut col = 0;
        for (j, block) in self.blocks.iter().enumerate() {
            ops.push(GradOp::Rows {
                block,
                ids: embedded.ids.index_axis(Axis(2), j),
                dy: dx.slice_move(s![.., .., col..col + block.cols]),
                lengths,
            });
            col += block.cols;
        }
    }
}
