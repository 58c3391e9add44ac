//! Writer-disjoint partitions: the 80/10/10 train / validation / test split and the folds of
//! a writer cross-validation.

use std::collections::{BTreeMap, BTreeSet};

use rand::rngs::Xoshiro256PlusPlus;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::{Dataset, Split};
use crate::{Error, Result};

/// The items of each writer (indices into `writers`), the writers in a seeded shuffle of
/// their sorted order.
fn shuffled_writer_groups(writers: &[&str], seed: u64) -> Vec<Vec<usize>> {
    let mut by_writer: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, w) in writers.iter().enumerate() {
        by_writer.entry(w).or_default().push(i);
    }
    let mut groups: Vec<Vec<usize>> = by_writer.into_values().collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    groups.shuffle(&mut rng);
    groups
}

/// Writer-disjoint split of items with these writers, about 80/10/10 of the items.
/// Writers are shuffled with the seed; each in turn joins the split furthest below its target
/// share (relative to the target; ties to train, then validation).
pub fn split_by_writer(writers: &[&str], seed: u64) -> Vec<Split> {
    let groups = shuffled_writer_groups(writers, seed);
    let n = writers.len() as f64;
    let target = [0.8 * n, 0.1 * n, 0.1 * n];
    let mut have = [0usize; 3];
    let mut out = vec![Split::Train; writers.len()];
    for g in groups {
        let k = (0..3)
            .max_by(|&a, &b| {
                let da = (target[a] - have[a] as f64) / target[a];
                let db = (target[b] - have[b] as f64) / target[b];
                da.total_cmp(&db).then(b.cmp(&a))
            })
            .unwrap();
        have[k] += g.len();
        for i in g {
            out[i] = Split::ALL[k];
        }
    }
    out
}

/// How a benchmark's expressions are split into train / validation / test.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SplitScheme {
    /// [`split_by_writer`] over all expressions.
    #[default]
    Writer,
    /// [`split_by_writer`] within each collection (a writer's stratum is the collection of
    /// their first expression), so that each split holds every collection's share: over all
    /// of crohme-all, two MathBrush sessions of 164 and 75 expressions made its test split
    /// one collection's.
    CollectionWriter,
}

impl SplitScheme {
    pub fn from_name(name: &str) -> Result<SplitScheme> {
        match name {
            "writer" => Ok(SplitScheme::Writer),
            "collection-writer" => Ok(SplitScheme::CollectionWriter),
            _ => Err(Error::invalid(format!(
                "unknown split scheme {name:?} (writer, collection-writer)"
            ))),
        }
    }

    pub fn is_default(&self) -> bool {
        *self == SplitScheme::default()
    }

    /// The split of items with these writers and collections (ids `collection/name`).
    pub fn split(self, ids: &[&str], writers: &[&str], seed: u64) -> Vec<Split> {
        if self == SplitScheme::Writer {
            return split_by_writer(writers, seed);
        }
        let mut stratum_of: BTreeMap<&str, &str> = BTreeMap::new();
        for (id, w) in ids.iter().zip(writers) {
            let collection = id.split_once('/').map_or("", |(c, _)| c);
            stratum_of.entry(w).or_insert(collection);
        }
        let mut strata: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
        for (i, w) in writers.iter().enumerate() {
            strata.entry(stratum_of[w]).or_default().push(i);
        }
        let mut out = vec![Split::Train; writers.len()];
        for items in strata.values() {
            let ws: Vec<&str> = items.iter().map(|&i| writers[i]).collect();
            for (&i, s) in items.iter().zip(split_by_writer(&ws, seed)) {
                out[i] = s;
            }
        }
        out
    }
}

/// Writer-disjoint folds for cross-validation: the fold (`0..k`) of each item, folds about
/// equal in items. Writers are shuffled with the seed, then taken largest first (a stable
/// sort, so the shuffle breaks ties); each joins the fold with the fewest items so far (ties to
/// the lower fold).
pub fn writer_folds(writers: &[&str], k: usize, seed: u64) -> Vec<usize> {
    let mut groups = shuffled_writer_groups(writers, seed);
    groups.sort_by_key(|g| std::cmp::Reverse(g.len()));
    let mut have = vec![0usize; k];
    let mut out = vec![0; writers.len()];
    for g in groups {
        let f = (0..k).min_by_key(|&f| (have[f], f)).expect("k > 0");
        have[f] += g.len();
        for i in g {
            out[i] = f;
        }
    }
    out
}

impl Dataset {
    /// The dataset re-split for fold `fold` of a `folds`-fold writer cross-validation
    /// ([`writer_folds`] over every expression, from `seed`): that fold is the test split, the
    /// next one (cyclically) validation, the rest train. Over the folds every expression is
    /// tested once, by a parser that never saw its writer.
    pub fn cross_validation_fold(&self, folds: usize, fold: usize, seed: u64) -> Result<Dataset> {
        let writers: Vec<&str> = self.expressions.iter().map(|e| e.writer.as_str()).collect();
        let distinct = writers.iter().collect::<BTreeSet<_>>().len();
        if folds < 3 || folds > distinct {
            return Err(Error::invalid(format!(
                "dataset {}: {folds} cross-validation folds: need at least 3 and at most its {distinct} writers",
                self.meta.name
            )));
        }
        if fold >= folds {
            return Err(Error::invalid(format!(
                "fold {fold} of {folds}: folds are numbered 0 to {}",
                folds - 1
            )));
        }
        let of = writer_folds(&writers, folds, seed);
        let mut ds = self.clone();
        for (e, f) in ds.expressions.iter_mut().zip(of) {
            e.split = if f == fold {
                Split::Test
            } else if f == (fold + 1) % folds {
                Split::Validation
            } else {
                Split::Train
            };
        }
        Ok(ds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// Within each collection, each split gets about its share (whole writers), and a writer
    /// who wrote in two collections stays in one split.
    #[test]
    fn collection_writer_split_stratifies_by_collection() {
        let mut ids = Vec::new();
        let mut writers = Vec::new();
        for (c, n_writers) in [("A", 40), ("B", 20)] {
            for w in 0..n_writers {
                for k in 0..5 {
                    ids.push(format!("{c}/{w}-{k}"));
                    writers.push(format!("{c}{w}"));
                }
            }
        }
        // A writer of collection A also wrote in B.
        ids.push("B/extra".into());
        writers.push("A3".into());
        let ids: Vec<&str> = ids.iter().map(|s| s.as_str()).collect();
        let ws: Vec<&str> = writers.iter().map(|s| s.as_str()).collect();
        let out = SplitScheme::CollectionWriter.split(&ids, &ws, 7);
        for c in ["A/", "B/"] {
            let mut n = [0usize; 3];
            for (id, s) in ids.iter().zip(&out) {
                if id.starts_with(c) {
                    n[Split::ALL.iter().position(|x| x == s).unwrap()] += 1;
                }
            }
            let total: usize = n.iter().sum();
            assert!(
                n[1] * 10 >= total * 8 / 10 && n[2] * 10 >= total * 8 / 10,
                "{c} {n:?}"
            );
        }
        let mut split_of: HashMap<&str, Split> = HashMap::new();
        for (w, s) in ws.iter().zip(&out) {
            assert_eq!(
                *split_of.entry(w).or_insert(*s),
                *s,
                "writer {w} in two splits"
            );
        }
        assert_eq!(out, SplitScheme::CollectionWriter.split(&ids, &ws, 7));
        assert_eq!(
            SplitScheme::Writer.split(&ids, &ws, 7),
            split_by_writer(&ws, 7)
        );
        assert!(SplitScheme::from_name("by-pen").is_err());
    }

    #[test]
    fn writer_disjoint_seeded_split() {
        let writers: Vec<String> = (0..400).map(|i| format!("w{}", (i * 7) % 37)).collect();
        let w: Vec<&str> = writers.iter().map(String::as_str).collect();
        let a = split_by_writer(&w, 5);
        assert_eq!(a, split_by_writer(&w, 5));
        assert_ne!(a, split_by_writer(&w, 6));
        let mut of: HashMap<&str, Split> = HashMap::new();
        for (wr, s) in w.iter().zip(&a) {
            assert_eq!(*of.entry(wr).or_insert(*s), *s, "writer {wr} in two splits");
        }
        let count = |s| a.iter().filter(|&&x| x == s).count();
        let (tr, va, te) = (
            count(Split::Train),
            count(Split::Validation),
            count(Split::Test),
        );
        assert!(
            (300..=340).contains(&tr) && (25..=55).contains(&va) && (25..=55).contains(&te),
            "{tr} {va} {te}"
        );
    }
}
