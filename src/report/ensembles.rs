//! Ensemble results beside Table 1: `<runs>/<dataset>/ensembles/<name>.<split>.json`, each the
//! `eval --json` output of an ensemble (`eval --model A --model B ...`) on the validation or
//! test split. The members' own test UAS comes from their runs' summaries (`<model>.json`
//! beside each model), so the report shows what deciding together adds.

use super::summary::read_summary;
use crate::error::{Error, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// One ensemble on one dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct EnsembleResult {
    pub dataset: String,
    pub name: String,
    pub members: usize,
    pub validation: f64,
    pub test: f64,
    /// Mean test UAS of the members alone.
    pub members_test: f64,
}

#[derive(Deserialize)]
struct EvalJson {
    uas: f64,
    split: String,
    models: Vec<PathBuf>,
}

fn read_eval(path: &Path) -> Result<EvalJson> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| {
        Error::parse(
            path.display(),
            e.line().max(1),
            format!("not an `eval --json` output: {e}"),
        )
    })
}

/// Every ensemble under `runs` (none when no dataset has an `ensembles` folder), sorted by
/// dataset, then name.
pub fn discover(runs: &Path) -> Result<Vec<EnsembleResult>> {
    let mut out = Vec::new();
    let mut datasets: Vec<PathBuf> = std::fs::read_dir(runs)
        .map_err(|e| Error::io(runs, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("ensembles").is_dir())
        .collect();
    datasets.sort();
    for d in datasets {
        let dataset = d
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let dir = d.join("ensembles");
        let mut tests: Vec<PathBuf> = std::fs::read_dir(&dir)
            .map_err(|e| Error::io(&dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.to_string_lossy().ends_with(".test.json"))
            .collect();
        tests.sort();
        for test_path in tests {
            let file = test_path
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            let name = file.trim_end_matches(".test.json").to_string();
            let val_path = dir.join(format!("{name}.validation.json"));
            let test = read_eval(&test_path)?;
            let val = read_eval(&val_path)?;
            for (e, want, p) in [(&test, "test", &test_path), (&val, "validation", &val_path)] {
                if e.split != want {
                    return Err(Error::parse(
                        p.display(),
                        1,
                        format!("split is {:?}, the file name says {want:?}", e.split),
                    ));
                }
            }
            if test.models != val.models || test.models.is_empty() {
                return Err(Error::invalid(format!(
                    "{}: its models differ from {}'s (or there are none)",
                    test_path.display(),
                    val_path.display()
                )));
            }
            let mut sum = 0.0;
            for m in &test.models {
                sum += read_summary(&m.with_extension("json"))?.test;
            }
            out.push(EnsembleResult {
                dataset: dataset.clone(),
                name,
                members: test.models.len(),
                validation: val.uas,
                test: test.uas,
                members_test: sum / test.models.len() as f64,
            });
        }
    }
    Ok(out)
}
