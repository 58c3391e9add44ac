//! The formats fuzzed, a valid seed input of each, and the reader that each input goes through:
//! the same entry points the commands use, from the file on disk on.

use std::path::{Path, PathBuf};

use ndarray::Array2;

use crate::algebra::crohme::read_expression;
use crate::algebra::dataset::featurize::symbol_features;
use crate::algebra::dataset::Dataset;
use crate::algebra::experiment::ParserConfig;
use crate::algebra::features::Featurizer;
use crate::imitation::config::ConfigFile;
use crate::nn::{HeadConfig, MlpPolicyConfig, Model, Policy, Seq2SeqConfig};
use crate::parsing::check::oracle_check;
use crate::parsing::conllu;
use crate::{Error, Result};

/// A file format the harness mutates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Format {
    /// A CoNLL-U file, read and then oracle-checked (as `oracle-check` does).
    Conllu,
    /// A CROHME InkML file beside a valid label graph, imported and featurised.
    Inkml,
    /// A CROHME label graph beside a valid InkML file, imported and featurised.
    Lg,
    /// A prepared dataset directory, one of its files mutated, loaded and its symbols read.
    Dataset,
    /// A model file (binary or JSON form), loaded and its policy stepped once.
    Model,
    /// A training config, read and checked.
    Config,
}

impl Format {
    pub const ALL: [Format; 6] = [
        Format::Conllu,
        Format::Inkml,
        Format::Lg,
        Format::Dataset,
        Format::Model,
        Format::Config,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Format::Conllu => "conllu",
            Format::Inkml => "inkml",
            Format::Lg => "lg",
            Format::Dataset => "dataset",
            Format::Model => "model",
            Format::Config => "config",
        }
    }

    pub fn from_name(s: &str) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.name() == s)
    }

    /// Its position in [`Format::ALL`], which seeds its inputs.
    pub fn index(self) -> usize {
        Format::ALL.iter().position(|&f| f == self).expect("listed")
    }
}

const CONLLU: &str = include_str!("../../data/sample.conllu");

const INKML: &str = r#"<ink xmlns="http://www.w3.org/2003/InkML">
<annotation type="truth">$x^2+1$</annotation>
<annotation type="writer">w1</annotation>
<trace id="0">10 10, 12 14, 14 18, 16 22</trace>
<trace id="1">16 10, 10 22</trace>
<trace id="2">20 4, 22 3, 24 4, 20 9, 25 9</trace>
<trace id="3">30 16, 38 16</trace>
<trace id="4">34 12, 34 20</trace>
<trace id="5">44 10, 46 8, 46 22</trace>
<traceGroup xml:id="9"><annotation type="truth">Segmentation</annotation>
 <traceGroup><annotation type="truth">x</annotation><traceView traceDataRef="0"/><traceView traceDataRef="1"/><annotationXML href="x_1"/></traceGroup>
 <traceGroup><annotation type="truth">2</annotation><traceView traceDataRef="2"/><annotationXML href="2_1"/></traceGroup>
 <traceGroup><annotation type="truth">+</annotation><traceView traceDataRef="3"/><traceView traceDataRef="4"/><annotationXML href="+_1"/></traceGroup>
 <traceGroup><annotation type="truth">1</annotation><traceView traceDataRef="5"/><annotationXML href="1_1"/></traceGroup>
</traceGroup></ink>
"#;

const LG: &str = "# IUD, x^2+1\n# Objects(4):\nO, x_1, x, 1.0, 0, 1\nO, 2_1, 2, 1.0, 2\n\
O, +_1, +, 1.0, 3, 4\nO, 1_1, 1, 1.0, 5\n\n# Relations from SRT:\nR, x_1, 2_1, Sup, 1.0\n\
R, x_1, +_1, Right, 1.0\nR, +_1, 1_1, Right, 1.0\n";

const CONFIGS: [&str; 4] = [
    include_str!("../../configs/table1/aggrevated-seq2seq.toml"),
    include_str!("../../configs/control/hopper.toml"),
    include_str!("../../configs/paper-aggrevated-natural.toml"),
    include_str!("../../configs/recognizer/conv.toml"),
];

/// The files of a prepared dataset that an input may replace.
const DATASET_FILES: [&str; 5] = [
    "dataset.json",
    "symbols.csv",
    "expressions.csv",
    "features.bin",
    "ink.bin",
];

/// The valid inputs every mutation starts from, and the scratch directory inputs are written
/// to (a fresh one per worker).
pub struct Seeds {
    scratch: PathBuf,
    /// A small prepared dataset's files, by [`DATASET_FILES`].
    dataset: Vec<Vec<u8>>,
    /// Its `dataset.json` without the checksums, as datasets from before them: mutations of
    /// the other files then reach their readers instead of stopping at the checksum.
    legacy_meta: Vec<u8>,
    /// Two small models in the binary and the JSON form, with checksums and (for the same
    /// reason) without them, as version 1.
    models: Vec<(Vec<u8>, &'static str)>,
    featurizer: Featurizer,
}

impl Seeds {
    /// Builds the seeds under `scratch` (created): a three-expression dataset cut from the
    /// shipped synthetic one, and two small models.
    pub fn new(scratch: &Path) -> Result<Seeds> {
        std::fs::create_dir_all(scratch).map_err(|e| Error::io(scratch, e))?;
        let mut ds = Dataset::open("synthetic")?;
        ds.expressions.truncate(3);
        ds.meta.expressions = ds.expressions.len();
        ds.meta.symbols = ds.expressions.iter().map(|e| e.len()).sum();
        let dir = scratch.join("seed-dataset");
        ds.save(&dir)?;
        let dataset: Vec<Vec<u8>> = DATASET_FILES
            .iter()
            .map(|f| std::fs::read(dir.join(f)).map_err(|e| Error::io(&dir.join(f), e)))
            .collect::<Result<_>>()?;
        let mut models = Vec::new();
        let mlp = MlpPolicyConfig {
            obs_dim: 6,
            hidden: vec![4],
            activation: crate::nn::Activation::Relu,
            head: HeadConfig::Categorical { actions: 3 },
        }
        .build()?;
        let s2s = Seq2SeqConfig {
            context_dim: 5,
            obs_dim: 4,
            hidden: 3,
            head: HeadConfig::Categorical { actions: 2 },
            pointers: 1,
            attention: true,
            embedding: None,
        }
        .build()?;
        let policies: [(&dyn Policy<f32>, &'static str); 2] =
            [(&mlp, "model.bin"), (&s2s, "model.json")];
        for (pol, name) in policies {
            let m = Model::new(
                pol,
                pol.init_params(1),
                "fuzz",
                (0..pol.head().config.out_dim())
                    .map(|a| format!("a{a}"))
                    .collect(),
                serde_json::json!({"seed": 1}),
            )?;
            let path = scratch.join(name);
            m.save(&path)?;
            let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
            models.push((version_1(&bytes)?, name));
            models.push((bytes, name));
        }
        let mut meta: serde_json::Value = serde_json::from_slice(&dataset[0])
            .map_err(|e| Error::invalid(format!("fuzz seed dataset.json: {e}")))?;
        if let Some(m) = meta.as_object_mut() {
            m.remove("sha256");
        }
        let legacy_meta =
            serde_json::to_vec_pretty(&meta).map_err(|e| Error::invalid(e.to_string()))?;
        Ok(Seeds {
            scratch: scratch.to_path_buf(),
            dataset,
            legacy_meta,
            models,
            featurizer: Featurizer::default(),
        })
    }

    /// Input `pick` of `format`'s valid seeds (taken modulo their number).
    pub fn seed(&self, format: Format, pick: usize) -> &[u8] {
        match format {
            Format::Conllu => CONLLU.as_bytes(),
            Format::Inkml => INKML.as_bytes(),
            Format::Lg => LG.as_bytes(),
            Format::Config => CONFIGS[pick % CONFIGS.len()].as_bytes(),
            Format::Model => &self.models[pick % self.models.len()].0,
            Format::Dataset => match (pick % DATASET_FILES.len(), self.legacy(pick)) {
                (0, true) => &self.legacy_meta,
                (k, _) => &self.dataset[k],
            },
        }
    }

    /// How many seeds `format` has.
    pub fn seeds(&self, format: Format) -> usize {
        match format {
            Format::Config => CONFIGS.len(),
            Format::Model => self.models.len(),
            Format::Dataset => 2 * DATASET_FILES.len(),
            _ => 1,
        }
    }

    /// Writes `input` where `format`'s reader looks (seed `pick`'s place) and reads it.
    /// `Ok(())`: accepted; `Err`: a clean error.
    pub fn run(&self, format: Format, pick: usize, input: &[u8]) -> Result<()> {
        let write =
            |path: &Path, bytes: &[u8]| std::fs::write(path, bytes).map_err(|e| Error::io(path, e));
        match format {
            Format::Conllu => {
                let path = self.scratch.join("input.conllu");
                write(&path, input)?;
                let sentences = conllu::read_file(&path)?;
                oracle_check(&sentences, "input.conllu", 1, 0.1).map(drop)
            }
            Format::Inkml | Format::Lg => {
                let (inkml, lg) = (
                    self.scratch.join("input.inkml"),
                    self.scratch.join("input.lg"),
                );
                let (ink_bytes, lg_bytes) = match format {
                    Format::Inkml => (input, LG.as_bytes()),
                    _ => (INKML.as_bytes(), input),
                };
                write(&inkml, ink_bytes)?;
                write(&lg, lg_bytes)?;
                let e = read_expression(&inkml, &lg, "fuzz/input", None)?;
                let strokes: Vec<&[Vec<[f64; 2]>]> =
                    e.symbols.iter().map(|s| s.strokes.as_slice()).collect();
                let boxes: Vec<_> = e.symbols.iter().map(|s| s.bbox).collect();
                let feats = symbol_features(&self.featurizer, &strokes, &boxes)?;
                // What import would store: finite features, or an error before that.
                if feats
                    .iter()
                    .any(|f| f.features.iter().chain(&f.ink).any(|v| !v.is_finite()))
                {
                    return Err(Error::invalid("featurised ink is not finite"));
                }
                Ok(())
            }
            Format::Dataset => {
                let dir = self.scratch.join("input-dataset");
                std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
                for (k, name) in DATASET_FILES.iter().enumerate() {
                    let bytes = match (k == pick % DATASET_FILES.len(), k, self.legacy(pick)) {
                        (true, _, _) => input,
                        (false, 0, true) => &self.legacy_meta,
                        _ => &self.dataset[k],
                    };
                    write(&dir.join(name), bytes)?;
                }
                let ds = Dataset::load(&dir)?;
                let _ = ds.split_sizes();
                for e in &ds.expressions {
                    e.tree.heads().iter().for_each(drop);
                }
                Ok(())
            }
            Format::Model => {
                let name = self.models[pick % self.models.len()].1;
                let path = self.scratch.join(format!("input-{name}"));
                write(&path, input)?;
                let m = Model::load(&path)?;
                let pol = m.policy()?;
                step_once(pol.as_ref(), &m.params)
            }
            Format::Config => {
                let text = std::str::from_utf8(input)
                    .map_err(|_| Error::invalid("input.toml: not valid UTF-8"))?;
                let file = ConfigFile::parse("input.toml", text)?;
                ParserConfig::from_file(file, None)?.check().map(drop)
            }
        }
    }
}

impl Seeds {
    /// Whether dataset seed `pick` is of the legacy form (no checksums).
    fn legacy(&self, pick: usize) -> bool {
        (pick / DATASET_FILES.len()) % 2 == 1
    }
}

/// The version-1 form of a model file (binary or JSON): no checksums.
fn version_1(bytes: &[u8]) -> Result<Vec<u8>> {
    let bad = |e: String| Error::invalid(format!("fuzz seed model: {e}"));
    let strip = |v: &mut serde_json::Value| {
        if let Some(m) = v.as_object_mut() {
            m.remove("sha256");
            m.insert("version".into(), 1.into());
        }
    };
    // The binary form: magic, the header's length (u64 LE), the header's JSON, the parameters.
    match bytes.iter().position(|&b| b == b'{') {
        Some(start) if start >= 8 && bytes[0] != b'{' => {
            let n =
                u64::from_le_bytes(bytes[start - 8..start].try_into().expect("8 bytes")) as usize;
            let mut h: serde_json::Value =
                serde_json::from_slice(&bytes[start..start + n]).map_err(|e| bad(e.to_string()))?;
            strip(&mut h);
            let head = serde_json::to_vec(&h).map_err(|e| bad(e.to_string()))?;
            let mut out = bytes[..start - 8].to_vec();
            out.extend_from_slice(&(head.len() as u64).to_le_bytes());
            out.extend_from_slice(&head);
            out.extend_from_slice(&bytes[start + n..]);
            Ok(out)
        }
        _ => {
            let mut v: serde_json::Value =
                serde_json::from_slice(bytes).map_err(|e| bad(e.to_string()))?;
            strip(&mut v);
            serde_json::to_vec(&v).map_err(|e| bad(e.to_string()))
        }
    }
}

/// One step of a loaded policy on zero inputs: a model whose sizes disagree with themselves
/// must fail here, not in a later command.
fn step_once(pol: &dyn Policy<f32>, params: &[f32]) -> Result<()> {
    let arch = pol.architecture();
    let context = match &arch {
        crate::nn::Architecture::Seq2Seq(c) => {
            Some(crate::nn::Context::new(&[Array2::<f32>::zeros((
                2,
                c.context_dim,
            ))
            .view()])?)
        }
        _ => None,
    };
    let mut state = pol.start(params, 1, context.as_ref())?;
    let obs = Array2::<f32>::zeros((1, pol.obs_dim()));
    pol.step(params, &mut state, obs.view(), None).map(drop)
}
