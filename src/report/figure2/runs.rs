//! The control runs behind Figure 2: `DIR/<env>/<algo>/seed<N>/run.csv` (the `train --env` log)
//! and `run.json` (its `--json` line) per run, and optionally `DIR/<env>/expert.json`
//! (`{"env", "expert_return_test"}`). Every file is checked against the folder it sits in and
//! against the others of its run; every error names the file (and the line, for CSV).

use crate::error::{Error, Result};
use crate::imitation::Algo;
use clap::ValueEnum;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// One row of a run's log: the mean greedy returns on the validation and test starts, where the
/// iteration was evaluated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    pub iteration: usize,
    pub validation: Option<f64>,
    pub test: Option<f64>,
}

/// What a run's `train --env --json` line says.
#[derive(Clone, Debug, PartialEq)]
pub struct ControlSummary {
    pub algo: String,
    pub env: String,
    pub best_iteration: usize,
    /// Returns of the policy kept on validation.
    pub validation: f64,
    pub test: f64,
    pub expert_test: f64,
    /// Trajectories per iteration, `config.algo.episodes`.
    pub episodes: usize,
    pub horizon: Option<usize>,
    /// `config.seed`, when recorded.
    pub seed: Option<u64>,
    /// Forward travel on the test starts (Hopper, Walker): (kept policy, expert).
    pub distance: Option<(f64, f64)>,
    pub seconds: f64,
}

/// One run: where it lies, its log and its summary.
#[derive(Clone, Debug)]
pub struct ControlRun {
    /// The environment's folder name.
    pub env: String,
    pub algo: Algo,
    pub seed: u64,
    pub csv: PathBuf,
    pub json: PathBuf,
    pub points: Vec<Point>,
    pub summary: ControlSummary,
}

/// The runs of one environment, and its expert's test return.
#[derive(Clone, Debug)]
pub struct EnvRuns {
    pub env: String,
    pub expert_test: f64,
    /// Where the expert's return was read: `expert.json`, or the first run's summary.
    pub expert_source: PathBuf,
    /// Sorted by algorithm (the paper's order), then seed.
    pub runs: Vec<ControlRun>,
}

/// The paper's order of the panels; other environments follow in name order.
pub const ENV_ORDER: [&str; 5] = [
    "CartPole-v1",
    "Acrobot-v1",
    "Acrobot-POMDP",
    "Hopper",
    "Walker",
];

/// Where an environment stands in the figure and the tables.
pub fn env_rank(env: &str) -> usize {
    ENV_ORDER
        .iter()
        .position(|e| e.eq_ignore_ascii_case(env))
        .unwrap_or(ENV_ORDER.len())
}

/// Where an algorithm stands: the paper's four first, then the other learners.
pub fn algo_rank(algo: Algo) -> usize {
    match algo {
        Algo::Aggrevated => 0,
        Algo::AggrevatedNatural => 1,
        Algo::Rl => 2,
        Algo::Tnpg => 3,
        other => 4 + super::super::paper::algo_rank(other),
    }
}

fn entries(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        out.push(e.map_err(|e| Error::io(dir, e))?.path());
    }
    out.sort();
    Ok(out)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Every environment under `dir` with at least one run, in the paper's order. A subfolder of
/// `dir` that holds neither `expert.json` nor an algorithm's folder is not an environment and is
/// passed over; inside an environment, every subfolder must be an algorithm's, and every
/// subfolder of an algorithm's a `seed<N>` holding `run.csv` and `run.json`.
pub fn discover(dir: &Path) -> Result<Vec<EnvRuns>> {
    let meta = std::fs::metadata(dir).map_err(|e| Error::io(dir, e))?;
    if !meta.is_dir() {
        return Err(Error::invalid(format!("{}: not a folder", dir.display())));
    }
    let mut envs = Vec::new();
    for env_dir in entries(dir)? {
        if !env_dir.is_dir() {
            continue;
        }
        let subs = entries(&env_dir)?;
        let is_algo = |p: &PathBuf| p.is_dir() && Algo::from_str(&file_name(p), false).is_ok();
        let expert_file = env_dir.join("expert.json");
        if !expert_file.is_file() && !subs.iter().any(is_algo) {
            continue;
        }
        if let Some(e) = read_env(&env_dir, &subs)? {
            envs.push(e);
        }
    }
    if envs.is_empty() {
        return Err(Error::invalid(format!(
            "{}: no control runs (expected <env>/<algo>/seed<N>/run.csv with run.json beside it)",
            dir.display()
        )));
    }
    envs.sort_by(|a, b| (env_rank(&a.env), &a.env).cmp(&(env_rank(&b.env), &b.env)));
    Ok(envs)
}

fn read_env(env_dir: &Path, subs: &[PathBuf]) -> Result<Option<EnvRuns>> {
    let env = file_name(env_dir);
    let mut runs = Vec::new();
    for algo_dir in subs.iter().filter(|p| p.is_dir()) {
        let name = file_name(algo_dir);
        let algo = Algo::from_str(&name, false).map_err(|_| {
            Error::invalid(format!(
                "{}: not an algorithm's folder (expected one of {})",
                algo_dir.display(),
                Algo::ALL.map(|a| a.name()).join(", ")
            ))
        })?;
        for seed_dir in entries(algo_dir)?.into_iter().filter(|p| p.is_dir()) {
            let seed = file_name(&seed_dir)
                .strip_prefix("seed")
                .filter(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
                .and_then(|s| s.parse::<u64>().ok())
                .ok_or_else(|| {
                    Error::invalid(format!(
                        "{}: not a seed's folder (expected seed<N>)",
                        seed_dir.display()
                    ))
                })?;
            runs.push(load_run(&env, algo, seed, &seed_dir)?);
        }
    }
    if runs.is_empty() {
        return Ok(None);
    }
    runs.sort_by_key(|r| (algo_rank(r.algo), r.seed));
    let expert_file = env_dir.join("expert.json");
    let (expert_test, expert_source) = if expert_file.is_file() {
        (read_expert(&expert_file, &env)?, expert_file)
    } else {
        (runs[0].summary.expert_test, runs[0].json.clone())
    };
    // Every run of an environment is scored against the same expert on the same starts.
    for r in &runs {
        if !same(r.summary.expert_test, expert_test) {
            return Err(Error::parse(
                r.json.display(),
                1,
                format!(
                    "expert_return.test {} differs from {} in {}: runs of another expert or horizon",
                    r.summary.expert_test,
                    expert_test,
                    expert_source.display()
                ),
            ));
        }
    }
    Ok(Some(EnvRuns {
        env,
        expert_test,
        expert_source,
        runs,
    }))
}

/// Equal up to the last digits of a printed f64.
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// Reads one seed's folder and checks that its log and summary are of this run.
pub fn load_run(env: &str, algo: Algo, seed: u64, dir: &Path) -> Result<ControlRun> {
    let csv = dir.join("run.csv");
    let json = dir.join("run.json");
    for f in [&csv, &json] {
        if !f.is_file() {
            return Err(Error::invalid(format!(
                "{}: missing (each seed's folder holds the `train --env` log run.csv and its --json line run.json)",
                f.display()
            )));
        }
    }
    let points = read_log(&csv)?;
    let summary = read_summary(&json)?;
    let at = |msg: String| Error::parse(json.display(), 1, msg);
    if summary.algo != algo.name() {
        return Err(at(format!(
            "algo is {:?} but the folder says {:?}",
            summary.algo,
            algo.name()
        )));
    }
    if !summary.env.eq_ignore_ascii_case(env) {
        return Err(at(format!(
            "env is {:?} but the folder says {env:?}",
            summary.env
        )));
    }
    if let Some(s) = summary.seed {
        if s != seed {
            return Err(at(format!(
                "config.seed is {s} but the folder says seed{seed}"
            )));
        }
    }
    let best = points
        .iter()
        .find(|p| p.iteration == summary.best_iteration)
        .ok_or_else(|| {
            at(format!(
                "best_iteration {} is not in {} (iterations 0..={})",
                summary.best_iteration,
                csv.display(),
                points.len() - 1
            ))
        })?;
    let agrees = |a: Option<f64>, b: f64| a.is_some_and(|a| same(a, b));
    if !agrees(best.validation, summary.validation) || !agrees(best.test, summary.test) {
        return Err(at(format!(
            "return validation {} / test {} at best_iteration {} differ from {} ({:?} / {:?}): not the same run",
            summary.validation,
            summary.test,
            summary.best_iteration,
            csv.display(),
            best.validation,
            best.test
        )));
    }
    Ok(ControlRun {
        env: env.to_string(),
        algo,
        seed,
        csv,
        json,
        points,
        summary,
    })
}

/// Reads a `train --env` log: the columns `iteration`, `validation` and `test` by name
/// (others are passed over), iterations 0, 1, 2, ... in order, finite returns where given.
pub fn read_log(path: &Path) -> Result<Vec<Point>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_log(&path.display().to_string(), &text)
}

/// [`read_log`] on text already read; `file` is the name errors carry.
pub fn parse_log(file: &str, text: &str) -> Result<Vec<Point>> {
    let at = |line: u64, msg: String| Error::parse(file, line as usize, msg);
    let line_of = |e: &csv::Error| e.position().map_or(1, |p| p.line());
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(text.as_bytes());
    let headers = rdr
        .headers()
        .map_err(|e| at(line_of(&e), format!("unreadable header: {e}")))?
        .clone();
    let column = |name: &str| {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            at(
                1,
                format!("no column {name:?} in the header (a `train --env` log)"),
            )
        })
    };
    let (ci, cv, ct) = (column("iteration")?, column("validation")?, column("test")?);
    let mut out: Vec<Point> = Vec::new();
    for row in rdr.records() {
        let row = row.map_err(|e| match e.kind() {
            csv::ErrorKind::UnequalLengths {
                expected_len, len, ..
            } => at(
                line_of(&e),
                format!("{len} fields, expected {expected_len}"),
            ),
            _ => at(line_of(&e), e.to_string()),
        })?;
        let line = row.position().map_or(1, |p| p.line());
        let field = |i: usize| row.get(i).unwrap_or("").trim();
        let iteration: usize = field(ci).parse().map_err(|_| {
            at(
                line,
                format!("iteration {:?} is not a whole number", field(ci)),
            )
        })?;
        if iteration != out.len() {
            return Err(at(
                line,
                format!("iteration {iteration}, expected {}", out.len()),
            ));
        }
        let value = |i: usize, name: &str| -> Result<Option<f64>> {
            let s = field(i);
            if s.is_empty() {
                return Ok(None);
            }
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(at(line, format!("{name} {s:?} is not a finite return"))),
            }
        };
        out.push(Point {
            iteration,
            validation: value(cv, "validation")?,
            test: value(ct, "test")?,
        });
    }
    if out.is_empty() {
        return Err(at(1, "no iterations after the header".into()));
    }
    if out.iter().all(|p| p.validation.is_none()) {
        return Err(at(1, "no iteration was evaluated on validation".into()));
    }
    Ok(out)
}

pub fn read_summary(path: &Path) -> Result<ControlSummary> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_summary(&path.display().to_string(), &text)
}

/// The value at a dotted path of a JSON object.
fn get<'a>(v: &'a Value, path: &str) -> Option<&'a Value> {
    path.split('.').try_fold(v, |v, k| v.get(k))
}

/// [`read_summary`] on text already read; `file` is the name errors carry.
pub fn parse_summary(file: &str, text: &str) -> Result<ControlSummary> {
    let v: Value = serde_json::from_str(text).map_err(|e| {
        Error::parse(
            file,
            e.line().max(1),
            format!("not a `train --env --json` line: {e}"),
        )
    })?;
    let at = |msg: String| Error::parse(file, 1, msg);
    let missing = |key: &str, what: &str| at(format!("{key}: missing or not {what}"));
    let string = |key: &str| {
        get(&v, key)
            .and_then(Value::as_str)
            .map(str::to_string)
            .ok_or_else(|| missing(key, "a string"))
    };
    let count = |key: &str| {
        get(&v, key)
            .and_then(Value::as_u64)
            .ok_or_else(|| missing(key, "a whole number"))
    };
    let number = |key: &str| {
        get(&v, key)
            .and_then(Value::as_f64)
            .filter(|x| x.is_finite())
            .ok_or_else(|| missing(key, "a finite number"))
    };
    let seconds = number("seconds")?;
    if seconds < 0.0 {
        return Err(at(format!("seconds {seconds} is not a time")));
    }
    let episodes = count("config.algo.episodes")? as usize;
    if episodes == 0 {
        return Err(at("config.algo.episodes is 0".into()));
    }
    let distance = match get(&v, "distance") {
        None | Some(Value::Null) => None,
        Some(_) => Some((number("distance.test")?, number("distance.expert_test")?)),
    };
    let optional_count = |key: &str| match get(&v, key) {
        None | Some(Value::Null) => Ok(None),
        Some(_) => count(key).map(Some),
    };
    Ok(ControlSummary {
        algo: string("algo")?,
        env: string("env")?,
        best_iteration: count("best_iteration")? as usize,
        validation: number("return.validation")?,
        test: number("return.test")?,
        expert_test: number("expert_return.test")?,
        episodes,
        horizon: optional_count("horizon")?.map(|h| h as usize),
        seed: optional_count("config.seed")?,
        distance,
        seconds,
    })
}

/// Reads `expert.json`: `{"env", "expert_return_test"}`, its env the folder's.
pub fn read_expert(path: &Path, env: &str) -> Result<f64> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let file = path.display().to_string();
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| Error::parse(&file, e.line().max(1), format!("not JSON: {e}")))?;
    let at = |msg: String| Error::parse(&file, 1, msg);
    let name = v
        .get("env")
        .and_then(Value::as_str)
        .ok_or_else(|| at("env: missing or not a string".into()))?;
    if !name.eq_ignore_ascii_case(env) {
        return Err(at(format!("env is {name:?} but the folder says {env:?}")));
    }
    v.get("expert_return_test")
        .and_then(Value::as_f64)
        .filter(|x| x.is_finite())
        .ok_or_else(|| at("expert_return_test: missing or not a finite number".into()))
}
