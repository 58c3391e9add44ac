//! What each row's runs were set to beyond the defaults, from the `config` that `train --json`
//! records, so that a table says which rows ran with settings of their own.

use crate::algebra::experiment::ParserConfig;
use crate::imitation::{Algo, PolicyKind};
use serde_json::Value;
use std::collections::BTreeMap;

/// Keys the table shows in columns of their own (or that cannot change a result).
const COLUMNS: [&str; 5] = ["algo.name", "iterations", "seed", "threads", "policy.kind"];

/// A row's settings beyond the defaults.
#[derive(Clone, Debug, PartialEq)]
pub enum RowSettings {
    /// Every seed's `key = value` pairs (dotted keys, TOML values), sorted by key.
    Same(Vec<(String, String)>),
    /// The seeds' settings differ, in these keys.
    Differ(Vec<String>),
    /// A summary without `config` (written before `train --json` recorded it).
    Unrecorded,
}

/// The settings of a run's `config` that differ from the defaults of its algorithm
/// ([`ParserConfig::for_algo`]) with its own policy's defaults ([`PolicyKind::named`]), the
/// recognizer's only when `recognized` (the parser reading its posteriors), leaving out
/// [`COLUMNS`]. A config holds only what its algorithm reads, so every key it shows took
/// effect. A key the run lacks but the default has (serialised only when set) reads `unset`.
pub fn non_default(config: &Value, recognized: bool) -> Vec<(String, String)> {
    let algo = config
        .pointer("/algo/name")
        .and_then(Value::as_str)
        .and_then(Algo::named)
        .unwrap_or(Algo::Aggrevated);
    let mut default = ParserConfig::for_algo(algo);
    let kind = config.pointer("/policy/kind").and_then(Value::as_str);
    if let Some(p) = kind.and_then(PolicyKind::named) {
        default.train.policy = p;
    }
    let default = default.to_json().expect("a config serialises");
    let (mut ours, mut base) = (BTreeMap::new(), BTreeMap::new());
    flatten("", config, &mut ours);
    flatten("", &default, &mut base);
    let shown = |k: &str| {
        let top = k.split('.').next().unwrap_or(k);
        !COLUMNS.contains(&k) && (recognized || top != "recognizer")
    };
    let mut out = Vec::new();
    for (k, v) in &ours {
        if base.get(k) != Some(v) && shown(k) {
            out.push((k.clone(), v.clone()));
        }
    }
    for k in base.keys() {
        if !ours.contains_key(k) && shown(k) {
            out.push((k.clone(), "unset".into()));
        }
    }
    out.sort();
    out
}

/// The settings of a row from its runs' configs (`None`: not recorded); `recognized` as for
/// [`non_default`].
pub fn row_settings(configs: &[Option<&Value>], recognized: bool) -> RowSettings {
    let Some(each) = configs.iter().copied().collect::<Option<Vec<&Value>>>() else {
        return RowSettings::Unrecorded;
    };
    let each: Vec<Vec<(String, String)>> = each
        .into_iter()
        .map(|c| non_default(c, recognized))
        .collect();
    let Some(first) = each.first() else {
        return RowSettings::Unrecorded;
    };
    if each.iter().all(|s| s == first) {
        return RowSettings::Same(first.clone());
    }
    let mut keys: Vec<String> = each
        .iter()
        .flatten()
        .filter(|kv| !each.iter().all(|s| s.contains(kv)))
        .map(|(k, _)| k.clone())
        .collect();
    keys.sort();
    keys.dedup();
    RowSettings::Differ(keys)
}

/// Leaves of `v` as dotted keys and TOML-style values (arrays whole).
fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, x, out);
            }
        }
        x => {
            out.insert(prefix.to_string(), x.to_string());
        }
    }
}

/// `key = value` of some settings joined by `sep` (empty for none): the markdown joins them by
/// `, `, the CSV by `; `.
pub fn describe(settings: &[(String, String)], sep: &str) -> String {
    settings
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(sep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imitation::ConfigFile;

    fn config(toml: &str, policy: &str) -> Value {
        let mut c =
            ParserConfig::from_file(ConfigFile::parse("t.toml", toml).unwrap(), None).unwrap();
        c.train.policy = PolicyKind::named(policy).unwrap();
        c.train.seed = 7;
        c.train.iterations = 500;
        c.to_json().unwrap()
    }

    #[test]
    fn lists_only_what_differs_from_the_policys_defaults() {
        let c = config(
            "[parsing]\ngeometry_jitter = 0.3\n[algo.adam]\nlr = 0.01\n[recognizer]\nink = true\nextra_data = \"pool\"\n",
            "mlp",
        );
        let s = non_default(&c, true);
        let keys: Vec<&str> = s.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(
            keys,
            [
                "algo.adam.lr",
                "parsing.geometry_jitter",
                "recognizer.extra_data",
                "recognizer.ink"
            ]
        );
        assert_eq!(
            describe(&s, ", "),
            "algo.adam.lr = 0.01, parsing.geometry_jitter = 0.3, recognizer.extra_data = \"pool\", recognizer.ink = true"
        );
        // Without posteriors the recognizer's settings do not count.
        assert_eq!(
            describe(&non_default(&c, false), ", "),
            "algo.adam.lr = 0.01, parsing.geometry_jitter = 0.3"
        );
        // Each algorithm against its own defaults: SL-RL's phase length is its setting.
        let slrl = config("[algo]\nname = \"sl-rl\"\nsl_iterations = 200\n", "seq2seq");
        assert_eq!(
            non_default(&slrl, true),
            [("algo.sl_iterations".into(), "200".into())]
        );
        // The MLP's 1000 units are its default; other widths are settings.
        let mut wide = c.clone();
        wide["policy"]["hidden"] = serde_json::json!([512]);
        assert!(non_default(&wide, true).contains(&("policy.hidden".into(), "[512]".into())));
        assert_eq!(non_default(&config("", "bilstm"), true), []);
        let mut gone = config("", "seq2seq");
        gone["algo"].as_object_mut().unwrap().remove("entropy");
        assert_eq!(
            non_default(&gone, true),
            [("algo.entropy".into(), "unset".into())]
        );
    }

    #[test]
    fn a_row_is_the_same_differs_or_unrecorded() {
        let a = config("[algo]\nsteps = 4\n", "seq2seq");
        let mut b = a.clone();
        b["seed"] = serde_json::json!(8);
        assert_eq!(
            row_settings(&[Some(&a), Some(&b)], true),
            RowSettings::Same(vec![("algo.steps".into(), "4".into())])
        );
        let c = config("[algo]\nsteps = 4\nlr_final = 0.1\n", "seq2seq");
        assert_eq!(
            row_settings(&[Some(&a), Some(&c)], true),
            RowSettings::Differ(vec!["algo.lr_final".into()])
        );
        assert_eq!(
            row_settings(&[Some(&a), None], true),
            RowSettings::Unrecorded
        );
    }
}
