//! Figure 2's table (`figure2.md`: per environment, each algorithm's final, best and kept test
//! returns against the expert's, beside the paper's claim) and its curves as CSV
//! (`figure2.csv`).

use super::curves::{relative_to_expert, AlgoCurve, EnvCurves, REACH};
use crate::imitation::Algo;
use crate::report::paper::{control_label, FIGURE2_CLAIMS, FIGURE2_SPEED_CLAIM};

/// The curves, one line per (environment, algorithm, evaluated iteration).
pub fn csv(envs: &[EnvCurves]) -> Vec<u8> {
    let mut s = String::from("env,algo,episodes,mean,std,n,iteration,min,max\n");
    for e in envs {
        for c in &e.curves {
            for p in &c.points {
                s.push_str(&format!(
                    "{},{},{},{},{},{},{},{},{}\n",
                    e.env,
                    c.algo.name(),
                    p.episodes,
                    p.mean,
                    p.std,
                    p.n,
                    p.iteration,
                    p.min,
                    p.max
                ));
            }
        }
    }
    s.into_bytes()
}

fn ret(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.1}")
    } else {
        "–".to_string()
    }
}

fn pm((m, s): (f64, f64)) -> String {
    format!("{} ± {}", ret(m), ret(s))
}

fn percent(r: Option<f64>) -> String {
    r.filter(|r| r.is_finite())
        .map_or("–".to_string(), |r| format!("{:+.1}%", 100.0 * r))
}

/// `1–10`, or `1, 3, 4`.
fn seed_list(seeds: &[u64]) -> String {
    let contiguous = seeds.windows(2).all(|w| w[1] == w[0] + 1);
    match seeds {
        [] => String::new(),
        [one] => one.to_string(),
        [a, .., b] if contiguous => format!("{a}–{b}"),
        _ => seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", "),
    }
}

fn is_aggrevated(a: Algo) -> bool {
    matches!(a, Algo::Aggrevated | Algo::AggrevatedNatural)
}

fn is_rl(a: Algo) -> bool {
    matches!(a, Algo::Rl | Algo::Tnpg)
}

/// Options of the table's header.
#[derive(Clone, Debug, Default)]
pub struct TableNotes {
    pub runs: String,
    pub wall_seconds: Option<f64>,
}

pub fn markdown(envs: &[EnvCurves], notes: &TableNotes) -> String {
    let runs: usize = envs
        .iter()
        .flat_map(|e| e.curves.iter().map(|c| c.seeds.len()))
        .sum();
    let mut s = String::from("# Figure 2: control tasks, return against episodes\n\n");
    s.push_str(&format!(
        "From `{}`: {runs} runs on {} environment{}. Returns are mean greedy returns (the negated \
         cost) on 100 fixed test starts; the curves of `figure2.png` and `figure2.csv` are the \
         validation returns (20 fixed starts) against episodes = iteration × K, mean ± 1 std over \
         seeds. *final*: the last iteration's test return; *best validation*: the best point of \
         the mean validation curve, with the mean test return there; *kept*: the test return of \
         the policy each seed kept on validation (`return.test`), mean ± std over seeds. *vs \
         expert* is (R − R\\*) / |R\\*| of the kept return: +25% beats the expert by 25%, −3% \
         reaches 97% of it (on Acrobot, whose returns are negative, −3% is 3% of |R\\*| below \
         it). *to expert*: the episodes after which the mean validation curve first comes within \
         {:.0}% of |R\\*| of the expert's return. *s/run*: the run's training seconds (`seconds`), \
         mean over seeds.\n",
        notes.runs,
        envs.len(),
        if envs.len() == 1 { "" } else { "s" },
        100.0 * REACH
    ));
    for e in envs {
        section(&mut s, e);
    }
    if let Some(w) = notes.wall_seconds {
        s.push_str(&format!(
            "\nWall time of the experiment script: {w:.0} s ({:.1} min).\n",
            w / 60.0
        ));
    }
    s
}

fn section(s: &mut String, e: &EnvCurves) {
    let distance = e.curves.iter().any(|c| c.summary.distance.is_some());
    s.push_str(&format!("\n## {}\n\n", e.env));
    let horizon = match e.horizons.as_slice() {
        [] => String::new(),
        [h] => format!(", H = {h}"),
        hs => format!(
            ", H = {} (the runs differ)",
            hs.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let expert_distance = e
        .expert_distance
        .map_or(String::new(), |d| format!(", distance {d:.2} m"));
    s.push_str(&format!(
        "Expert: test return {}{expert_distance}{horizon}.\n\n",
        ret(e.expert_test)
    ));
    s.push_str("| algorithm | K | seeds | final test | best validation (episodes) | test there | kept test | vs expert | to expert |");
    if distance {
        s.push_str(" distance (m) |");
    }
    s.push_str(" s/run |\n|---|---|---|---|---|---|---|---|---|");
    if distance {
        s.push_str("---|");
    }
    s.push_str("---|\n");
    for c in &e.curves {
        let m = &c.summary;
        let last = c.points.last().map_or(0, |p| p.episodes);
        let reach = m
            .episodes_to_expert
            .map_or(format!("not in {last}"), |n| n.to_string());
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} ({}) | {} | {} | {} | {reach} |",
            control_label(c.algo),
            c.episodes,
            seed_list(&c.seeds),
            pm(m.final_test),
            ret(m.best.1),
            m.best.0,
            m.best.2.map_or("–".to_string(), ret),
            pm(m.kept_test),
            percent(relative_to_expert(m.kept_test.0, e.expert_test)),
        ));
        if distance {
            s.push_str(&format!(
                " {} |",
                m.distance.map_or("–".to_string(), |d| format!("{d:.2}"))
            ));
        }
        s.push_str(&format!(" {:.1} |\n", m.seconds));
    }
    s.push('\n');
    claims(s, e);
}

fn claims(s: &mut String, e: &EnvCurves) {
    let ours: Vec<String> = e
        .curves
        .iter()
        .filter(|c| is_aggrevated(c.algo))
        .map(|c| {
            format!(
                "{} {}",
                control_label(c.algo),
                percent(relative_to_expert(c.summary.kept_test.0, e.expert_test))
            )
        })
        .collect();
    let ours = if ours.is_empty() {
        "no AggreVaTeD runs".to_string()
    } else {
        ours.join(", ")
    };
    match FIGURE2_CLAIMS
        .iter()
        .find(|c| c.env.eq_ignore_ascii_case(&e.env))
    {
        Some(c) => s.push_str(&format!(
            "- Paper: {} ({}). Ours (kept test): {ours}.\n",
            c.text,
            percent(Some(c.relative))
        )),
        None => s.push_str(&format!(
            "- The paper has no such panel. Ours (kept test): {ours}.\n"
        )),
    }
    s.push_str(&format!(
        "- Paper: {FIGURE2_SPEED_CLAIM}. Ours: {}\n",
        speed(&e.curves)
    ));
}

/// Episodes to come within reach of the expert, AggreVaTeD's against the RL baselines'.
fn speed(curves: &[AlgoCurve]) -> String {
    let reach = |pick: fn(Algo) -> bool| -> Option<Option<usize>> {
        let cs: Vec<&AlgoCurve> = curves.iter().filter(|c| pick(c.algo)).collect();
        (!cs.is_empty()).then(|| cs.iter().filter_map(|c| c.summary.episodes_to_expert).min())
    };
    match (reach(is_aggrevated), reach(is_rl)) {
        (None, _) | (_, None) => "not measured (AggreVaTeD or the RL baselines missing).".into(),
        (Some(None), Some(None)) => {
            "neither AggreVaTeD nor the RL baselines came within reach of the expert: undecided."
                .into()
        }
        (Some(Some(a)), Some(None)) => format!(
            "AggreVaTeD within reach of the expert after {a} episodes, the RL baselines never: holds."
        ),
        (Some(None), Some(Some(r))) => format!(
            "the RL baselines within reach of the expert after {r} episodes, AggreVaTeD never: does not hold."
        ),
        (Some(Some(a)), Some(Some(r))) => format!(
            "AggreVaTeD within reach of the expert after {a} episodes, the RL baselines after {r}: {}.",
            match a.cmp(&r) {
                std::cmp::Ordering::Less => "holds",
                std::cmp::Ordering::Equal => "a tie",
                std::cmp::Ordering::Greater => "does not hold",
            }
        ),
    }
}
