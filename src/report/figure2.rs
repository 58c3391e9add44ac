//! Figure 2 of the paper: on each control task (CartPole-v1, Acrobot-v1, Acrobot-POMDP, Hopper,
//! Walker) the return of AggreVaTeD (regular and natural), REINFORCE and TNPG against the number
//! of episodes, with the expert's return; and a table of their final, best and kept returns
//! against the expert's beside the paper's claims.
//!
//! Input: `DIR/<env>/<algo>/seed<N>/run.csv` (the `train --env` log) and `run.json` (its
//! `--json` line) per run, and optionally `DIR/<env>/expert.json` ([`runs`]), as
//! `scripts/figure2.sh` writes them.

pub mod curves;
pub mod plot;
pub mod runs;
pub mod table;

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// What [`write_figure2`] read and wrote.
#[derive(Clone, Debug)]
pub struct Figure2Files {
    pub envs: usize,
    pub runs: usize,
    pub files: Vec<PathBuf>,
}

/// Reads every run under `runs_dir` and writes `figure2.csv`, `figure2.md` and `figure2.png`
/// into `out` (the tables first, so that they survive a drawing error).
pub fn write_figure2(
    runs_dir: &Path,
    out: &Path,
    wall_seconds: Option<f64>,
) -> Result<Figure2Files> {
    let found = runs::discover(runs_dir)?;
    let envs = found
        .iter()
        .map(curves::env_curves)
        .collect::<Result<Vec<_>>>()?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let notes = table::TableNotes {
        runs: runs_dir.display().to_string(),
        wall_seconds,
    };
    let mut files = Vec::new();
    let mut put = |name: &str, bytes: &[u8]| -> Result<()> {
        let p = out.join(name);
        crate::io::write_atomic(&p, bytes)?;
        files.push(p);
        Ok(())
    };
    put("figure2.csv", &table::csv(&envs))?;
    put("figure2.md", table::markdown(&envs, &notes).as_bytes())?;
    put("figure2.png", &plot::render_png(&envs)?)?;
    Ok(Figure2Files {
        envs: envs.len(),
        runs: found.iter().map(|e| e.runs.len()).sum(),
        files,
    })
}
