//! A treebank's three files, found by their UD names (`<lang>_<name>-ud-train.conllu`,
//! `-ud-dev`, `-ud-test`) in its directory, and read.

use crate::error::{Error, Result};
use crate::parsing::conllu::{self, Sentence};
use std::path::{Path, PathBuf};

/// Where a treebank's training, development and test files are.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TreebankFiles {
    /// The file names' common stem (`en_ewt`), or the directory's name.
    pub name: String,
    pub train: PathBuf,
    pub dev: PathBuf,
    pub test: PathBuf,
}

impl TreebankFiles {
    /// Whether `dir` is a directory holding a `*-ud-train.conllu` file: what `train --data`
    /// reads as a treebank rather than a prepared algebra dataset.
    pub fn looks_like(dir: &Path) -> bool {
        dir.is_dir() && matching(dir, "train").is_ok_and(|m| !m.is_empty())
    }

    /// The three files of the treebank in `dir`: exactly one of each split.
    pub fn find(dir: &Path) -> Result<TreebankFiles> {
        let one = |split: &str| -> Result<PathBuf> {
            let mut found = matching(dir, split)?;
            match found.len() {
                1 => Ok(found.remove(0)),
                0 => Err(Error::invalid(format!(
                    "{}: no *-ud-{split}.conllu file (a UD treebank has train, dev and test files)",
                    dir.display()
                ))),
                n => Err(Error::invalid(format!(
                    "{}: {n} *-ud-{split}.conllu files, expected one",
                    dir.display()
                ))),
            }
        };
        let train = one("train")?;
        let name = train
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_suffix("-ud-train.conllu"))
            .map(str::to_string)
            .unwrap_or_else(|| dir.display().to_string());
        Ok(TreebankFiles {
            name,
            train,
            dev: one("dev")?,
            test: one("test")?,
        })
    }
}

/// The files of `dir` named `*-ud-<split>.conllu`, sorted.
fn matching(dir: &Path, split: &str) -> Result<Vec<PathBuf>> {
    let suffix = format!("-ud-{split}.conllu");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        if path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.ends_with(&suffix))
        {
            out.push(path);
        }
    }
    out.sort();
    Ok(out)
}

/// A treebank's sentences, split as its files are.
#[derive(Clone, Debug)]
pub struct Treebank {
    pub files: TreebankFiles,
    pub train: Vec<Sentence>,
    pub dev: Vec<Sentence>,
    pub test: Vec<Sentence>,
}

impl Treebank {
    /// Reads the treebank in `dir`; every file must hold at least one sentence.
    pub fn open(dir: &Path) -> Result<Treebank> {
        let files = TreebankFiles::find(dir)?;
        let read = |p: &Path| -> Result<Vec<Sentence>> {
            let s = conllu::read_file(p)?;
            if s.iter().all(|s| s.is_empty()) {
                return Err(Error::invalid(format!("{}: no sentences", p.display())));
            }
            Ok(s)
        };
        Ok(Treebank {
            train: read(&files.train)?,
            dev: read(&files.dev)?,
            test: read(&files.test)?,
            files,
        })
    }
}
