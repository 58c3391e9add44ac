//! Reading config files: defaults under what the file gives (sections too: `[algo.adam] lr =
//! 0.01` keeps the default's clipping), `--set key=value` overrides, and errors that name the
//! file and line of the key at fault.

use super::place::{ConfigSource, KeyError};
use super::{Algo, TrainConfig};
use crate::error::{Error, Result};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::Path;

/// Sections tagged by `kind`, whose other keys depend on it: read whole, never merged with a
/// default of another kind.
const WHOLE: [&str; 2] = ["policy", "algo.natural.solver"];

/// A config as read (a file, or nothing) with the command line's overrides, from which the
/// application takes its own sections and the rest becomes a [`TrainConfig`].
#[derive(Clone, Debug)]
pub struct ConfigFile {
    table: toml::Table,
    /// Where each key was given, for the errors of reading and of validation.
    source: ConfigSource,
}

impl ConfigFile {
    /// No file: every setting at its default.
    pub fn empty() -> ConfigFile {
        ConfigFile {
            table: toml::Table::new(),
            source: ConfigSource::default(),
        }
    }

    pub fn read(path: &Path) -> Result<ConfigFile> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        ConfigFile::parse(&path.display().to_string(), &text)
    }

    /// `text` as the contents of a file called `name`.
    pub fn parse(name: &str, text: &str) -> Result<ConfigFile> {
        let table: toml::Table = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map_or(1, |s| 1 + text[..s.start].matches('\n').count());
            Error::parse(name, line, e.message().to_string())
        })?;
        Ok(ConfigFile {
            table,
            source: ConfigSource::file(name, text),
        })
    }

    /// Applies `KEY=VALUE` (`--set`): a dotted key and a TOML value; a value that is not TOML
    /// reads as a string (`--set recognizer.extra_data=../pool`).
    pub fn set(&mut self, assignment: &str) -> Result<()> {
        let bad = |m: &str| Error::invalid(format!("--set {assignment}: {m}"));
        let (key, value) = assignment
            .split_once('=')
            .ok_or_else(|| bad("expected KEY=VALUE"))?;
        let path: Vec<String> = key
            .trim()
            .split('.')
            .map(|k| k.trim().to_string())
            .collect();
        if path.iter().any(|k| k.is_empty()) {
            return Err(bad("empty key"));
        }
        let value = value.trim();
        let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        // `algo = "NAME"` is the section `[algo] name = "NAME"`: a key set under it extends it.
        if path.len() > 1 && path[0] == "algo" {
            if let Some(toml::Value::String(name)) = self.table.get("algo").cloned() {
                let mut t = toml::Table::new();
                t.insert("name".into(), toml::Value::String(name));
                self.table.insert("algo".into(), toml::Value::Table(t));
            }
        }
        let mut table = &mut self.table;
        for k in &path[..path.len() - 1] {
            let entry = table
                .entry(k.clone())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            table = match entry {
                toml::Value::Table(t) => t,
                _ => return Err(bad(&format!("{k} is not a section"))),
            };
        }
        table.insert(path[path.len() - 1].clone(), value);
        self.source.set(path.join("."));
        Ok(())
    }

    /// Gives section `section` (one of [`WHOLE`]) the `kind` it lacks: `--set
    /// policy.hidden=[32]` then reads as `--policy mlp`'s kind instead of failing for want of
    /// one. A section that names its kind keeps it; errors in the section stay placed where
    /// its keys were given.
    pub fn default_kind(&mut self, section: &str, kind: &str) {
        if let Some(toml::Value::Table(t)) = self.table.get_mut(section) {
            t.entry("kind")
                .or_insert_with(|| toml::Value::String(kind.into()));
        }
    }

    /// Where the keys were given: validation errors of the config read are placed by it.
    pub fn source(&self) -> &ConfigSource {
        &self.source
    }

    /// Whether the config gives section or key `key` (top level).
    pub fn has(&self, key: &str) -> bool {
        self.table.contains_key(key)
    }

    /// Takes out the application's section `key`, filled in from `T::default()`.
    pub fn take_section<T: DeserializeOwned + Serialize + Default>(
        &mut self,
        key: &str,
    ) -> Result<T> {
        let given = match self.table.remove(key) {
            None => toml::Table::new(),
            Some(toml::Value::Table(t)) => t,
            Some(_) => return Err(self.error(&[key.to_string()], "expected a section")),
        };
        self.read_merged(&T::default(), &given, &[key.to_string()])
    }

    /// The training config: the defaults of the algorithm the file's `[algo] name` (or `algo
    /// = "NAME"`) names, or `algo` when given (the command line's `--algo`), under what the
    /// file gives. Call after the application has taken its sections: what is left must all
    /// be training settings.
    pub fn train_config(mut self, algo: Option<Algo>) -> Result<TrainConfig> {
        let at = ["algo".to_string()];
        let mut given_algo = match self.table.remove("algo") {
            None => toml::Table::new(),
            Some(toml::Value::String(s)) => {
                let mut t = toml::Table::new();
                t.insert("name".into(), toml::Value::String(s));
                t
            }
            Some(toml::Value::Table(t)) => t,
            Some(_) => return Err(self.error(&at, "expected a section or an algorithm's name")),
        };
        let named = match given_algo.get("name") {
            None => None,
            Some(toml::Value::String(s)) => Some(Algo::named(s).ok_or_else(|| {
                let names: Vec<_> = Algo::ALL.iter().map(|a| a.name()).collect();
                self.error(
                    &["algo".into(), "name".into()],
                    &format!("unknown algorithm '{s}' (one of {})", names.join(", ")),
                )
            })?),
            Some(_) => return Err(self.error(&["algo".into(), "name".into()], "expected a string")),
        };
        let chosen = match (named, algo) {
            (Some(n), Some(a)) if n != a => {
                if given_algo.len() > 1 {
                    return Err(self.error(
                        &at,
                        &format!(
                            "the section sets {}'s settings, and --algo asks for {}",
                            n.name(),
                            a.name()
                        ),
                    ));
                }
                a
            }
            (_, Some(a)) | (Some(a), None) => a,
            (None, None) => Algo::Aggrevated,
        };
        given_algo.insert("name".into(), toml::Value::String(chosen.name().into()));
        let mut given = std::mem::take(&mut self.table);
        given.insert("algo".into(), toml::Value::Table(given_algo));
        let default = TrainConfig::for_algo(chosen);
        self.read_merged(&default, &given, &[])
    }

    /// `given` (found at `prefix` in the file) over `default`, deserialized; an error names the
    /// first key of `given` that cannot be read.
    fn read_merged<T: DeserializeOwned + Serialize>(
        &self,
        default: &T,
        given: &toml::Table,
        prefix: &[String],
    ) -> Result<T> {
        let base = toml::Table::try_from(default)
            .map_err(|e| Error::invalid(format!("the default config does not serialize: {e}")))?;
        let mut merged = base.clone();
        merge(&mut merged, given, prefix);
        let first = match T::deserialize(toml::Value::Table(merged)) {
            Ok(v) => return Ok(v),
            Err(e) => e,
        };
        // Which key: add the given keys one at a time until the reading fails.
        let mut acc = base;
        for leaf in leaves(given, prefix) {
            let mut one = toml::Table::new();
            insert_path(&mut one, &leaf.0[prefix.len()..], leaf.1.clone());
            merge(&mut acc, &one, prefix);
            if let Err(e) = T::deserialize(toml::Value::Table(acc.clone())) {
                // An unknown key is named where it stands, not at the leaf below it.
                let mut path = leaf.0;
                if let Some(i) = unknown_field(e.message())
                    .and_then(|k| path.iter().skip(prefix.len()).position(|p| p == k))
                {
                    path.truncate(prefix.len() + i + 1);
                }
                return Err(self.error(&path, e.message()));
            }
        }
        Err(self.error(prefix, first.message()))
    }

    /// An error about the key at `path`: at its line in the file, or naming the override.
    fn error(&self, path: &[String], msg: &str) -> Error {
        self.source.place_read(KeyError::new(path.join("."), msg))
    }
}

/// The key of serde's "unknown field `KEY`, expected ..." message.
fn unknown_field(msg: &str) -> Option<&str> {
    msg.strip_prefix("unknown field `")?.split('`').next()
}

/// Deep merge of `given` into `into`; the sections in [`WHOLE`] are replaced, not merged.
fn merge(into: &mut toml::Table, given: &toml::Table, prefix: &[String]) {
    for (k, v) in given {
        let mut path = prefix.to_vec();
        path.push(k.clone());
        let whole = WHOLE.contains(&path.join(".").as_str());
        match (into.get_mut(k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) if !whole => merge(a, b, &path),
            _ => {
                into.insert(k.clone(), v.clone());
            }
        }
    }
}

/// The keys of `t` with their values, in order, sections in [`WHOLE`] as one.
fn leaves(t: &toml::Table, prefix: &[String]) -> Vec<(Vec<String>, toml::Value)> {
    let mut out = Vec::new();
    for (k, v) in t {
        let mut path = prefix.to_vec();
        path.push(k.clone());
        match v {
            toml::Value::Table(sub) if !WHOLE.contains(&path.join(".").as_str()) => {
                out.extend(leaves(sub, &path))
            }
            _ => out.push((path, v.clone())),
        }
    }
    out
}

fn insert_path(t: &mut toml::Table, path: &[String], v: toml::Value) {
    match path {
        [] => {}
        [k] => {
            t.insert(k.clone(), v);
        }
        [k, rest @ ..] => {
            let e = t
                .entry(k.clone())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if let toml::Value::Table(sub) = e {
                insert_path(sub, rest, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imitation::config::AggrevatedSettings;
    use crate::imitation::AlgoConfig;
    use crate::nn::Solver;

    fn read(text: &str) -> Result<TrainConfig> {
        ConfigFile::parse("t.toml", text)?.train_config(None)
    }

    fn aggrevated(c: &TrainConfig) -> &AggrevatedSettings {
        match &c.algo {
            AlgoConfig::Aggrevated(s) => s,
            other => panic!("not aggrevated: {other:?}"),
        }
    }

    #[test]
    fn partial_sections_keep_the_defaults_of_their_other_keys() {
        let c = read("[algo.adam]\nlr = 0.01\n").unwrap();
        let d = AggrevatedSettings::default();
        assert_eq!(aggrevated(&c).adam.lr, 0.01);
        assert_eq!(aggrevated(&c).adam.clip_norm, d.adam.clip_norm);
        assert_eq!(aggrevated(&c).adam.beta2, d.adam.beta2);
        let n = read("[algo]\nname = \"aggrevated-natural\"\n[algo.natural]\nmax_kl = 0.05\n");
        let AlgoConfig::AggrevatedNatural(n) = n.unwrap().algo else {
            panic!("not natural")
        };
        assert_eq!(n.natural.max_kl, 0.05);
        assert_eq!(n.natural.damping, crate::nn::Damping::Diagonal);
        assert_eq!(n.natural.solver, Solver::Woodbury);
        // The empty file is the default, a full one reads back as itself, and a name alone
        // gives that algorithm's defaults.
        assert_eq!(read("").unwrap(), TrainConfig::default());
        for algo in Algo::ALL {
            let full = toml::to_string(&TrainConfig::for_algo(algo)).unwrap();
            assert_eq!(read(&full).unwrap(), TrainConfig::for_algo(algo), "{full}");
            let named = format!("algo = \"{}\"\n", algo.name());
            assert_eq!(read(&named).unwrap(), TrainConfig::for_algo(algo));
        }
        // A tagged section is read whole: the solver's own keys follow its kind.
        let cg = "[algo]\nname = \"aggrevated-natural\"\n[algo.natural.solver]\nkind = \"cg\"\niters = 7\n";
        let AlgoConfig::AggrevatedNatural(n) = read(cg).unwrap().algo else {
            panic!("not natural")
        };
        assert_eq!(n.natural.solver, Solver::Cg { iters: 7 });
    }

    fn line(e: &Error) -> Option<usize> {
        match e {
            Error::Parse { line, .. } => Some(*line),
            _ => None,
        }
    }

    #[test]
    fn errors_name_the_line_of_the_key_at_fault() {
        let e = read("iterations = 3\n[algo.adam]\nlr = \"fast\"\n").unwrap_err();
        assert_eq!(line(&e), Some(3), "{e}");
        assert!(e.to_string().starts_with("t.toml:3: algo.adam.lr: "), "{e}");
        let text =
            "[algo]\nname = \"aggrevated-natural\"\n[algo.natural]\nmax_kl = 0.05\nlambada = 1\n";
        let e = read(text).unwrap_err();
        assert_eq!(line(&e), Some(5), "{e}");
        assert!(e.to_string().contains("lambada"), "{e}");
        // A key of another algorithm is unknown to this one.
        let e = read("[algo]\nname = \"sl\"\nsteps = 4\n").unwrap_err();
        assert_eq!(line(&e), Some(3), "{e}");
        let e = read("[algo]\nname = \"sgd\"\n").unwrap_err();
        assert_eq!(line(&e), Some(2), "{e}");
        assert!(e.to_string().contains("unknown algorithm 'sgd'"), "{e}");
        let e = read("seed = 1\nepisodes = 4\n").unwrap_err();
        assert_eq!(line(&e), Some(2), "{e}");
        // Syntax errors come from the first reading.
        assert!(line(&read("[adam\n").unwrap_err()).is_some());
        // A section the application did not take is an unknown key of the training config.
        let e = read("[parsing]\ngeometry_jitter = 0.3\n").unwrap_err();
        assert_eq!(line(&e), Some(1), "{e}");
    }

    #[test]
    fn overrides_and_the_command_lines_algorithm() {
        let mut f = ConfigFile::parse("t.toml", "[algo]\nsteps = 2\n").unwrap();
        f.set("algo.steps=4").unwrap();
        f.set("algo.adam.lr = 0.01").unwrap();
        f.set("iterations=7").unwrap();
        let c = f.train_config(None).unwrap();
        assert_eq!((aggrevated(&c).steps, aggrevated(&c).adam.lr), (4, 0.01));
        assert_eq!(c.iterations, 7);
        let mut f = ConfigFile::parse("t.toml", "algo = \"dagger\"\n").unwrap();
        f.set("algo.steps=3").unwrap();
        let AlgoConfig::Dagger(d) = f.train_config(None).unwrap().algo else {
            panic!("not dagger")
        };
        assert_eq!(d.steps, 3);
        // A value that is not TOML is a string; a wrong one is an error naming the override.
        let mut f = ConfigFile::empty();
        f.set("algo.steps=many").unwrap();
        let e = f.train_config(None).unwrap_err().to_string();
        assert!(e.starts_with("--set algo.steps: "), "{e}");
        assert!(ConfigFile::empty().set("no value").is_err());
        assert!(ConfigFile::empty().set(".x=1").is_err());
        // --algo replaces a bare name, and refuses to drop another algorithm's settings.
        let bare = ConfigFile::parse("t.toml", "algo = \"sl\"\n").unwrap();
        assert_eq!(
            bare.train_config(Some(Algo::Dagger)).unwrap().algo(),
            Algo::Dagger
        );
        let set = ConfigFile::parse("t.toml", "[algo]\nname = \"sl\"\nepisodes = 9\n").unwrap();
        let e = set.clone().train_config(Some(Algo::Dagger)).unwrap_err();
        assert_eq!(line(&e), Some(1), "{e}");
        let same = set.train_config(Some(Algo::Sl)).unwrap();
        assert_eq!(same.algo.episodes(), Some(9));
        // Sections the application takes are read with their own defaults.
        #[derive(Debug, Default, PartialEq, Serialize, serde::Deserialize)]
        #[serde(default, deny_unknown_fields)]
        struct App {
            a: u32,
            b: u32,
        }
        let mut f = ConfigFile::parse("t.toml", "seed = 3\n[app]\nb = 2\n").unwrap();
        assert_eq!(f.take_section::<App>("app").unwrap(), App { a: 0, b: 2 });
        assert_eq!(f.train_config(None).unwrap().seed, 3);
        let mut f = ConfigFile::parse("t.toml", "[app]\nc = 2\n").unwrap();
        let e = f.take_section::<App>("app").unwrap_err();
        assert_eq!(line(&e), Some(2), "{e}");
    }
}
