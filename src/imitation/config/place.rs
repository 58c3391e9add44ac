//! Where a config's keys were written, so that a validation error can name the place of the
//! key at fault: validation says only which key ([`KeyError`]), and [`ConfigSource::place`]
//! finds its line in the file, the `--set` or the flag that gave it, or none (a default).

use crate::error::Error;

/// A config value found invalid, by its dotted key (`algo.adam.lr`), before it is placed.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyError {
    /// The key at fault, then keys it is checked against (`iterations` for
    /// `algo.sl_iterations`): the first one that was written anywhere gives the place.
    keys: Vec<String>,
    msg: String,
}

impl KeyError {
    pub fn new(key: impl Into<String>, msg: impl Into<String>) -> KeyError {
        KeyError {
            keys: vec![key.into()],
            msg: msg.into(),
        }
    }

    /// Also placed by `key` when the key at fault was not written (a default compared with a
    /// written value).
    pub fn or_at(mut self, key: impl Into<String>) -> KeyError {
        self.keys.push(key.into());
        self
    }

    /// The same error with its keys under section `prefix`.
    pub fn under(mut self, prefix: &str) -> KeyError {
        for k in &mut self.keys {
            *k = if k.is_empty() {
                prefix.to_string()
            } else {
                format!("{prefix}.{k}")
            };
        }
        self
    }

    /// The same keys with another message.
    pub fn with_message(mut self, msg: impl Into<String>) -> KeyError {
        self.msg = msg.into();
        self
    }

    /// The key at fault, dotted.
    pub fn key(&self) -> &str {
        &self.keys[0]
    }

    pub fn message(&self) -> &str {
        &self.msg
    }

    /// The error of a config that was not read from anywhere (built in code, or defaults).
    pub fn unplaced(self) -> Error {
        ConfigSource::default().place(self)
    }
}

/// What a config was read from: a file's text, the `--set` overrides and the flags applied
/// over both (each later one overriding the earlier for the keys it names).
#[derive(Clone, Debug, Default)]
pub struct ConfigSource {
    /// The file's name and text; none without `--config`.
    file: Option<(String, String)>,
    /// Keys set by `--set`, dotted.
    overrides: Vec<String>,
    /// Keys set by command-line flags, with the flag.
    flags: Vec<(String, String)>,
}

impl ConfigSource {
    pub fn file(name: &str, text: &str) -> ConfigSource {
        ConfigSource {
            file: Some((name.into(), text.into())),
            ..ConfigSource::default()
        }
    }

    /// Records that `--set` gave `key`.
    pub fn set(&mut self, key: String) {
        self.overrides.push(key);
    }

    /// Records that command-line flag `flag` (`--iterations`) gave `key`.
    pub fn flag(&mut self, key: &str, flag: &str) {
        self.flags.push((key.into(), flag.into()));
    }

    /// `e` at the place its key was given: `file:line: key: msg`, `--set key: msg`,
    /// `--flag: key: msg`, or `config: key: msg` for a key at its default.
    pub fn place(&self, e: KeyError) -> Error {
        self.locate(e, false)
    }

    /// [`Self::place`] for an error in reading a key the file gives: a key the reading made
    /// (`algo.name` of `algo = "NAME"`) is at the line of the section above it.
    pub(super) fn place_read(&self, e: KeyError) -> Error {
        self.locate(e, true)
    }

    fn locate(&self, e: KeyError, partial: bool) -> Error {
        // A key is given by an override of it, of a section above it, or of a key under it
        // (an error about section `algo` when `--set algo.steps=4` rewrote it).
        let covers = |given: &str, key: &str| {
            given == key
                || key.starts_with(&format!("{given}."))
                || given.starts_with(&format!("{key}."))
        };
        let with_key = |k: &str| {
            if k.is_empty() {
                e.msg.clone()
            } else {
                format!("{k}: {}", e.msg)
            }
        };
        for key in &e.keys {
            if let Some((_, flag)) = self.flags.iter().rev().find(|(k, _)| covers(k, key)) {
                return Error::invalid(format!("{flag}: {}", with_key(key)));
            }
            if self.overrides.iter().any(|o| covers(o, key)) {
                return Error::invalid(format!("--set {}", with_key(key)));
            }
            if let Some((name, text)) = &self.file {
                let path: Vec<String> = match key.as_str() {
                    "" => Vec::new(),
                    k => k.split('.').map(String::from).collect(),
                };
                if let Some(line) = line_of(text, &path, partial) {
                    return Error::parse(name, line, with_key(key));
                }
            }
        }
        Error::invalid(format!("config: {}", with_key(e.key())))
    }
}

/// The line of the key at `path` in TOML `text`: where it is written, or with `partial` where
/// the deepest section above it that is written is (line 1 for the whole file).
fn line_of(text: &str, path: &[String], partial: bool) -> Option<usize> {
    let line = |s: std::ops::Range<usize>| 1 + text[..s.start].matches('\n').count();
    let doc = toml_edit::ImDocument::parse(text).ok()?;
    let mut table: &dyn toml_edit::TableLike = doc.as_table();
    let mut span = None;
    for (i, k) in path.iter().enumerate() {
        let Some((key, item)) = table.get_key_value(k) else {
            return partial.then(|| span.map_or(1, line));
        };
        span = key.span().or_else(|| item.span()).or(span);
        if i + 1 < path.len() {
            match item.as_table_like() {
                Some(t) => table = t,
                None => return partial.then(|| span.map_or(1, line)),
            }
        }
    }
    Some(span.map_or(1, line))
}

#[cfg(test)]
mod tests {
    use crate::imitation::ConfigFile;

    /// The validation error of config `text` (a file `t.toml`) with the `--set` overrides.
    fn check(text: &str, sets: &[&str]) -> String {
        let mut f = ConfigFile::parse("t.toml", text).unwrap();
        for s in sets {
            f.set(s).unwrap();
        }
        let source = f.source().clone();
        let c = f.train_config(None).unwrap();
        c.check_in(&source).unwrap_err().to_string()
    }

    #[test]
    fn validation_errors_name_the_file_key_and_line() {
        let e = check("seed = 2\n[algo.adam]\nlr = -1\n", &[]);
        assert!(e.starts_with("t.toml:3: algo.adam.lr: "), "{e}");
        assert!(
            e.contains("learning rate must be finite and > 0, got -1"),
            "{e}"
        );
        // Dotted keys and inline tables sit on their own line.
        let e = check("seed = 2\n\nalgo.adam.beta2 = 1.5\n", &[]);
        assert!(e.starts_with("t.toml:3: algo.adam.beta2: "), "{e}");
        let e = check("[policy]\nkind = \"mlp\"\nhidden = [16, 0]\n", &[]);
        assert!(e.starts_with("t.toml:3: policy.hidden: "), "{e}");
        let e = check(
            "[algo]\nname = \"aggrevated-natural\"\n[algo.natural]\nmax_kl = 0\n",
            &[],
        );
        assert!(e.starts_with("t.toml:4: algo.natural.max_kl: "), "{e}");
        assert!(
            e.contains("algo (aggrevated-natural): natural: max_kl"),
            "{e}"
        );
        // A default compared with a written key is placed at the written one.
        let e = check("iterations = 10\n[algo]\nname = \"sl-rl\"\n", &[]);
        assert!(e.starts_with("t.toml:1: iterations: "), "{e}");
        assert!(
            e.contains("sl_iterations (20) must be below iterations (10)"),
            "{e}"
        );
        // --set names itself; a default written nowhere names the key only.
        let e = check("[algo.adam]\nlr = 0.1\n", &["algo.adam.lr=-1"]);
        assert!(e.starts_with("--set algo.adam.lr: "), "{e}");
        let e = check("", &["algo.adam={lr = -1}"]);
        assert!(e.starts_with("--set algo.adam.lr: "), "{e}");
        let e = check("algo = \"sl-rl\"\n", &["iterations=5"]);
        assert!(e.starts_with("--set iterations: "), "{e}");
        let c = crate::imitation::TrainConfig {
            eval_every: 0,
            ..Default::default()
        };
        let e = c.check().unwrap_err().to_string();
        assert_eq!(e, "config: eval_every: eval_every must be at least 1");
    }

    #[test]
    fn flags_and_sections_are_placed_too() {
        let f = ConfigFile::parse("t.toml", "iterations = 3\nthreads = 2\n").unwrap();
        let mut source = f.source().clone();
        let mut c = f.train_config(None).unwrap();
        c.threads = 5000;
        source.flag("threads", "--threads");
        let e = c.check_in(&source).unwrap_err().to_string();
        assert!(
            e.starts_with("--threads: threads: threads = 5000 is above"),
            "{e}"
        );
    }
}
