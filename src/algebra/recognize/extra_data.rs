//! Extra training symbols from another prepared dataset ([`RecognizerConfig::extra_data`]),
//! relabelled into the parser's dataset's classes and kept writer-disjoint from what a fit is
//! scored on.

use std::collections::HashSet;

use ndarray::{Array2, Axis};

use super::config::RecognizerConfig;
use super::inputs::{expression_rows, Columns};
use crate::algebra::dataset::{Dataset, Expression, Symbol};
use crate::error::{Error, Result};

/// Labelled symbols another prepared dataset lends a recognizer for `ds`
/// ([`RecognizerConfig::extra_data`]): its expressions that `ds` does not hold, their symbols
/// of `ds`'s classes relabelled into `ds`'s class list.
pub struct ExtraData {
    pub pool: Dataset,
    /// Index into `ds`'s classes of each pool class; `None` for classes `ds` lacks.
    class_map: Vec<Option<usize>>,
    /// Pool expressions `ds` does not hold, with the writer's presence in `ds`.
    usable: Vec<(usize, bool)>,
}

impl ExtraData {
    /// The pool `cfg` names for `ds`, checked against it; `None` when it names none.
    pub fn open(ds: &Dataset, cfg: &RecognizerConfig) -> Result<Option<ExtraData>> {
        let Some(path) = cfg.extra_data.as_deref() else {
            return Ok(None);
        };
        let pool = Dataset::open(path)
            .map_err(|e| Error::invalid(format!("recognizer extra_data {path}: {e}")))?;
        let (a, b) = (&ds.meta, &pool.meta);
        let mismatch = |what: &str| {
            Err(Error::invalid(format!(
                "recognizer extra_data {path}: its {what} differs from dataset {}'s",
                a.name
            )))
        };
        if (a.image_size, a.margin, a.stroke_width) != (b.image_size, b.margin, b.stroke_width) {
            return mismatch("rendering (image size, margin, stroke width)");
        }
        if a.hog != b.hog || a.hog_dim != b.hog_dim {
            return mismatch("HoG configuration");
        }
        if cfg.ink && a.ink_dim != b.ink_dim {
            return mismatch("online feature width");
        }
        let class_map = b
            .classes
            .iter()
            .map(|c| a.classes.iter().position(|d| d == c))
            .collect();
        let held: HashSet<&str> = ds.expressions.iter().map(|e| e.id.as_str()).collect();
        let writers: HashSet<&str> = ds.expressions.iter().map(|e| e.writer.as_str()).collect();
        let usable = pool
            .expressions
            .iter()
            .enumerate()
            .filter(|(_, e)| !held.contains(e.id.as_str()))
            .map(|(i, e)| (i, writers.contains(e.writer.as_str())))
            .collect();
        Ok(Some(ExtraData {
            pool,
            class_map,
            usable,
        }))
    }

    /// Pool expressions `ds` does not hold, each with whether its writer wrote in `ds`.
    pub fn candidates(&self) -> impl Iterator<Item = (&Expression, bool)> + '_ {
        self.usable
            .iter()
            .map(|&(i, in_ds)| (&self.pool.expressions[i], in_ds))
    }

    /// The pool expressions a fit that trains on `ds`'s expressions by `writers` may add:
    /// those by these writers, or by writers `ds` does not hold.
    pub fn expressions<'a>(
        &'a self,
        writers: &'a HashSet<&str>,
    ) -> impl Iterator<Item = &'a Expression> + 'a {
        self.candidates()
            .filter(move |(e, in_ds)| !in_ds || writers.contains(e.writer.as_str()))
            .map(|(e, _)| e)
    }

    /// [`expression_rows`] of those expressions' symbols of known classes, labelled in
    /// `ds`'s class list.
    pub fn rows(
        &self,
        writers: &HashSet<&str>,
        cols: Columns,
    ) -> Result<(Array2<f32>, Vec<usize>)> {
        let es: Vec<&Expression> = self.expressions(writers).collect();
        let known = |s: &Symbol| self.class_map[s.class_id].is_some();
        let (x, y) = expression_rows(&self.pool, es.iter().copied(), known, cols)?;
        let y = y
            .into_iter()
            .map(|c| self.class_map[c].expect("filtered to known classes"))
            .collect();
        Ok((x, y))
    }

    /// Training rows `x`, `y` followed by the pool's [`ExtraData::rows`] for `writers`.
    pub fn extend(
        &self,
        x: Array2<f32>,
        mut y: Vec<usize>,
        writers: &HashSet<&str>,
        cols: Columns,
    ) -> Result<(Array2<f32>, Vec<usize>)> {
        let (xe, ye) = self.rows(writers, cols)?;
        let x = ndarray::concatenate(Axis(0), &[x.view(), xe.view()])
            .map_err(|e| Error::invalid(format!("recognizer extra_data: {e}")))?;
        y.extend(ye);
        Ok((x, y))
    }
}
