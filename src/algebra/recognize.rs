//! A symbol classifier whose class posteriors a parser can read beside (or instead of) HoG.
//!
//! Why: with the gold class of every symbol as its appearance, AggreVaTeD's MLP parser reaches
//! 0.914 test UAS on crohme-equations, against 0.819 from HoG; recognising the symbol is most
//! of what the parser's network has to learn from 321 training equations. A classifier trained
//! on every training symbol at once learns it from ten times more examples than the parser's
//! per-decision gradient sees.
//!
//! Input per symbol: HoG, box width and height and log aspect ratio (in median symbol heights),
//! and optionally the online pen features of [`super::ink`], standardised with the training
//! mean and spread. Network: ReLU MLP, softmax over the classes,
//! cross-entropy, Adam with decoupled weight decay, seeded minibatches.

use ndarray::{s, Array2, Array3, ArrayView2, Axis};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use super::dataset::{Dataset, Split, Symbol};
use super::features::GEOMETRY_DIM;
use crate::error::{Error, Result};
use crate::nn::{
    Actions, Activation, AdamConfig, DistBatch, EpisodeBatch, HeadConfig, MlpPolicy,
    MlpPolicyConfig, Objective, Policy,
};

/// Width, height, log aspect ratio.
pub const SHAPE_DIM: usize = 3;
/// Columns of the geometry rows the classifier reads (see `dataset::GEOMETRY_NAMES`).
const WIDTH: usize = 2;
const HEIGHT: usize = 3;

/// Hyperparameters of [`SymbolClassifier::fit`], validated there.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecognizerConfig {
    pub hidden: Vec<usize>,
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    /// Decoupled weight decay per step, times `lr`.
    pub weight_decay: f64,
    /// Writer folds for the out-of-fold posteriors of the training split.
    pub folds: usize,
    /// Networks fitted from different seeds whose posteriors are averaged (bagging by seed):
    /// the parser's UAS moved by up to 0.013 between two recognizers of one configuration.
    pub members: usize,
    /// Read the online pen features beside HoG (the dataset must have them). Off by default:
    /// they raise the recognizer's validation accuracy on crohme-equations (0.839 to 0.862,
    /// mean of seeds 1-3) but lowered the bilstm parser's validation UAS built on its posteriors
    /// (0.934 / 0.934 to 0.914 / 0.914, seeds 1 / 2). Under writer cross-validation (seq2seq,
    /// seeds 1-3) they raise the pooled UAS from 0.823 / 0.843 / 0.834 to 0.846 / 0.855 /
    /// 0.831: a candidate default, not yet tried in the table.
    pub ink: bool,
    /// A prepared dataset whose symbols join the training data: every symbol of a class the
    /// parser's dataset knows, in an expression that dataset does not hold, by a writer whose
    /// own expressions there the fit trains on (or who wrote none there). So no fit sees a
    /// writer it is scored or out-of-fold on. Rendering, HoG and online features must match.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub extra_data: Option<String>,
    /// Posteriors the parser reads are p^(1/T), renormalised: T > 1 softens a recognizer that
    /// puts all its mass on one class, right or wrong, so that the parser can tell a confident
    /// posterior from an unsure one. A number, or `"auto"`: the T that fits the training
    /// split's out-of-fold posteriors best ([`fit_temperature`]). The fit does not depend on
    /// it (caches are shared). Under writer cross-validation on crohme-equations, "auto" (T
    /// about 2.2) raises seq2seq's pooled UAS from 0.823 / 0.843 / 0.834 to 0.841 / 0.846 /
    /// 0.845 (seeds 1-3), and bilstm's from 0.861 to 0.874 (seed 1); so "auto" is the
    /// default (`temperature = 1` reads the posteriors as they are).
    #[serde(skip_serializing_if = "Temperature::is_default")]
    pub temperature: Temperature,
}

/// How the posteriors a parser reads are tempered (see [`temper`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Temperature {
    /// This T; 1 leaves the posteriors as they are.
    Fixed(f64),
    /// The T of least negative log-likelihood on the training split's out-of-fold posteriors:
    /// the best T differs between recognizers (about 2 for the default one on crohme-equations,
    /// about 4 with `ink` and `extra_data`), and these posteriors are the held-out ones the
    /// parser trains on.
    #[default]
    Auto,
}

impl Temperature {
    /// The posteriors as the recognizer gives them (the default before "auto").
    pub const UNTEMPERED: Temperature = Temperature::Fixed(1.0);

    fn is_default(&self) -> bool {
        *self == Temperature::default()
    }
}

impl Serialize for Temperature {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Temperature::Fixed(t) => s.serialize_f64(*t),
            Temperature::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Temperature {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Number(f64),
            Name(String),
        }
        match Raw::deserialize(d)? {
            Raw::Number(t) => Ok(Temperature::Fixed(t)),
            Raw::Name(n) if n == "auto" => Ok(Temperature::Auto),
            Raw::Name(n) => Err(serde::de::Error::custom(format!(
                "temperature is a number or \"auto\", got \"{n}\""
            ))),
        }
    }
}

fn is_one(t: &f64) -> bool {
    *t == 1.0
}

/// Bounds of the temperatures [`fit_temperature`] searches.
pub const TEMPERATURE_RANGE: (f64, f64) = (0.25, 32.0);

/// Mean negative log-likelihood of labels `y` under rows `p` tempered by `t`. A zero
/// probability counts as 1e-30, so one underflowed row cannot make it infinite.
pub fn tempered_nll(p: ArrayView2<f32>, y: &[usize], t: f64) -> f64 {
    const FLOOR: f64 = 1e-30;
    let beta = 1.0 / t;
    let mut total = 0.0;
    for (row, &c) in p.rows().into_iter().zip(y) {
        let logs = row.iter().map(|&v| (v as f64).max(FLOOR).ln() * beta);
        let max = logs.clone().fold(f64::NEG_INFINITY, f64::max);
        let lse = max + logs.map(|l| (l - max).exp()).sum::<f64>().ln();
        total += lse - (row[c] as f64).max(FLOOR).ln() * beta;
    }
    total / y.len().max(1) as f64
}

/// The temperature in [`TEMPERATURE_RANGE`] of least [`tempered_nll`] on `p` and `y`. The NLL
/// is convex in 1/T (a log-sum-exp of functions linear in it, less one), so a golden-section
/// search on 1/T finds the minimum.
pub fn fit_temperature(p: ArrayView2<f32>, y: &[usize]) -> Result<f64> {
    if p.nrows() != y.len() || y.is_empty() {
        return Err(Error::invalid(format!(
            "temperature: {} posterior rows for {} labels",
            p.nrows(),
            y.len()
        )));
    }
    if let Some(&bad) = y.iter().find(|&&c| c >= p.ncols()) {
        return Err(Error::invalid(format!(
            "temperature: label {bad} of {} classes",
            p.ncols()
        )));
    }
    let f = |beta: f64| tempered_nll(p, y, 1.0 / beta);
    let (mut lo, mut hi) = (1.0 / TEMPERATURE_RANGE.1, 1.0 / TEMPERATURE_RANGE.0);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut fa, mut fb) = (f(a), f(b));
    for _ in 0..60 {
        if fa <= fb {
            hi = b;
            (b, fb) = (a, fa);
            a = hi - g * (hi - lo);
            fa = f(a);
        } else {
            lo = a;
            (a, fa) = (b, fb);
            b = lo + g * (hi - lo);
            fb = f(b);
        }
    }
    let beta = (lo + hi) / 2.0;
    if !f(beta).is_finite() {
        return Err(Error::invalid(
            "temperature: the posteriors' log-likelihood is not finite",
        ));
    }
    Ok(1.0 / beta)
}

fn one() -> f64 {
    1.0
}

/// Rows of probabilities raised to 1/`t` and renormalised; `t` = 1 leaves them as they are.
pub fn temper(p: &mut Array2<f32>, t: f64) {
    if t == 1.0 {
        return;
    }
    let e = (1.0 / t) as f32;
    for mut row in p.rows_mut() {
        row.mapv_inplace(|v| v.powf(e));
        let sum = row.sum();
        if sum > 0.0 {
            row /= sum;
        }
    }
}

impl Default for RecognizerConfig {
    fn default() -> Self {
        RecognizerConfig {
            hidden: vec![512],
            epochs: 60,
            batch: 64,
            lr: 1e-3,
            weight_decay: 1e-2,
            folds: 5,
            members: 1,
            ink: false,
            extra_data: None,
            temperature: Temperature::default(),
        }
    }
}

impl RecognizerConfig {
    /// The settings a fit depends on: all but the temperature, which applies after it. Cache
    /// keys hash these, so fits that differ only in temperature share one cache.
    pub fn fit_settings(&self) -> RecognizerConfig {
        RecognizerConfig {
            temperature: Temperature::default(),
            ..self.clone()
        }
    }

    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::invalid(format!("recognizer: {m}")));
        if self.hidden.contains(&0) {
            return bad("hidden layer widths must be positive".into());
        }
        if self.epochs == 0 || self.batch == 0 {
            return bad("epochs and batch must be positive".into());
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad(format!("lr must be finite and > 0, got {}", self.lr));
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad(format!(
                "weight_decay must be finite and >= 0, got {}",
                self.weight_decay
            ));
        }
        if self.members == 0 {
            return bad("members must be at least 1".into());
        }
        if let Temperature::Fixed(t) = self.temperature {
            if !(t.is_finite() && t > 0.0) {
                return bad(format!("temperature must be finite and > 0, got {t}"));
            }
        }
        if self.folds < 2 {
            return bad(format!("folds must be at least 2, got {}", self.folds));
        }
        Ok(())
    }
}

/// A trained classifier: input standardisation, network, parameters, class names.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SymbolClassifier {
    pub classes: Vec<String>,
    mean: Vec<f32>,
    scale: Vec<f32>,
    network: MlpPolicyConfig,
    params: Vec<f32>,
    /// Parameters of the further members (none for one network), averaged with `params`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    more: Vec<Vec<f32>>,
    /// Online feature columns its inputs end with; 0 for HoG and shape only (and for
    /// classifiers saved before online features existed).
    #[serde(default)]
    ink_dim: usize,
    /// [`RecognizerConfig::temperature`] its posteriors are tempered with.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    temperature: f64,
}

/// Classifier inputs: HoG row followed by width, height, log aspect ratio, then the online
/// features `ink` (which may have no columns).
pub fn inputs(
    hog: ArrayView2<f32>,
    geometry: ArrayView2<f32>,
    ink: ArrayView2<f32>,
) -> Result<Array2<f32>> {
    if hog.nrows() != geometry.nrows() || geometry.ncols() <= HEIGHT || ink.nrows() != hog.nrows() {
        return Err(Error::invalid(format!(
            "recognizer: {} HoG rows against a geometry of shape {:?} and {} online feature rows",
            hog.nrows(),
            geometry.dim(),
            ink.nrows()
        )));
    }
    let (n, h) = hog.dim();
    let mut x = Array2::zeros((n, h + SHAPE_DIM + ink.ncols()));
    x.slice_mut(s![.., ..h]).assign(&hog);
    x.slice_mut(s![.., h + SHAPE_DIM..]).assign(&ink);
    for i in 0..n {
        let (w, ht) = (geometry[[i, WIDTH]], geometry[[i, HEIGHT]]);
        x[[i, h]] = w;
        x[[i, h + 1]] = ht;
        x[[i, h + 2]] = ((w + 1e-2) / (ht + 1e-2)).ln();
    }
    Ok(x)
}

impl SymbolClassifier {
    /// Trains on rows `x` (from [`inputs`], the last `ink_dim` columns online features)
    /// labelled `y` (indices into `classes`).
    pub fn fit(
        x: ArrayView2<f32>,
        y: &[usize],
        classes: Vec<String>,
        ink_dim: usize,
        cfg: &RecognizerConfig,
        seed: u64,
    ) -> Result<SymbolClassifier> {
        cfg.validate()?;
        let (n, d) = x.dim();
        if ink_dim + SHAPE_DIM > d {
            return Err(Error::invalid(format!(
                "recognizer: {d} inputs cannot end with {ink_dim} online features"
            )));
        }
        if n == 0 || y.len() != n {
            return Err(Error::invalid(format!(
                "recognizer: {n} training rows, {} labels",
                y.len()
            )));
        }
        if let Some(&bad) = y.iter().find(|&&c| c >= classes.len()) {
            return Err(Error::invalid(format!(
                "recognizer: label {bad} of {} classes",
                classes.len()
            )));
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("recognizer: a training input is not finite"));
        }
        let mean = x.mean_axis(Axis(0)).expect("n > 0");
        let std = x.std_axis(Axis(0), 0.0);
        let scale: Vec<f32> = std.iter().map(|&s| 1.0 / s.max(1e-3)).collect();
        let network = MlpPolicyConfig {
            obs_dim: d,
            hidden: cfg.hidden.clone(),
            activation: Activation::Relu,
            head: HeadConfig::Categorical {
                actions: classes.len(),
            },
        };
        let policy = network.build()?;
        let mut clf = SymbolClassifier {
            classes,
            mean: mean.to_vec(),
            scale,
            params: Vec::new(),
            more: Vec::new(),
            network,
            ink_dim,
            temperature: 1.0,
        };
        let z = clf.standardise(x);
        for m in 0..cfg.members {
            // Member 0 keeps the seed, so one member is the classifier of before.
            let params = train(
                &policy,
                z.view(),
                y,
                cfg,
                seed.wrapping_add(7919 * m as u64),
            )?;
            if m == 0 {
                clf.params = params;
            } else {
                clf.more.push(params);
            }
        }
        Ok(clf)
    }

    /// Standardised copy in row-major layout (the network reads rows as contiguous slices).
    fn standardise(&self, x: ArrayView2<f32>) -> Array2<f32> {
        let mut z = x.as_standard_layout().into_owned();
        for mut row in z.rows_mut() {
            for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.scale) {
                *v = (*v - m) * s;
            }
        }
        z
    }

    pub fn input_dim(&self) -> usize {
        self.mean.len()
    }

    fn members(&self) -> impl Iterator<Item = &Vec<f32>> {
        std::iter::once(&self.params).chain(&self.more)
    }

    /// Networks whose posteriors it averages.
    pub fn num_members(&self) -> usize {
        1 + self.more.len()
    }

    /// Online feature columns it reads (0: none).
    pub fn ink_dim(&self) -> usize {
        self.ink_dim
    }

    /// Its inputs for symbols with these features: `ink` is dropped when it reads none, and
    /// must have its width otherwise.
    pub fn inputs_for(
        &self,
        hog: ArrayView2<f32>,
        geometry: ArrayView2<f32>,
        ink: ArrayView2<f32>,
    ) -> Result<Array2<f32>> {
        if self.ink_dim == 0 {
            return inputs(hog, geometry, ink.slice(s![.., ..0]));
        }
        if ink.ncols() != self.ink_dim {
            return Err(Error::invalid(format!(
                "the recognizer reads {} online features per symbol, the data has {}{}",
                self.ink_dim,
                ink.ncols(),
                if ink.ncols() == 0 {
                    " (a dataset prepared before them: import it again)"
                } else {
                    ""
                }
            )));
        }
        inputs(hog, geometry, ink)
    }

    /// Class posteriors, one row per input row.
    pub fn posteriors(&self, x: ArrayView2<f32>) -> Result<Array2<f32>> {
        if x.ncols() != self.input_dim() {
            return Err(Error::invalid(format!(
                "recognizer reads {} inputs per symbol, got {}",
                self.input_dim(),
                x.ncols()
            )));
        }
        let n = x.nrows();
        let c = self.classes.len();
        if n == 0 {
            return Ok(Array2::zeros((0, c)));
        }
        let policy: MlpPolicy = self.network.build()?;
        let need = Policy::<f32>::num_params(&policy);
        if let Some(bad) = self.members().find(|p| p.len() != need) {
            return Err(Error::invalid(format!(
                "recognizer has {} parameters, its network needs {need}",
                bad.len()
            )));
        }
        let z = self.standardise(x);
        let batch = EpisodeBatch {
            obs: z.insert_axis(Axis(0)),
            lengths: vec![1; n],
            legal: None,
            context: None,
        };
        let mut mean = Array2::zeros((n, c));
        for params in self.members() {
            match policy.forward(params, &batch)?.dist {
                DistBatch::Categorical { probs, .. } => mean += &probs.index_axis(Axis(0), 0),
                DistBatch::Gaussian { .. } => unreachable!("a categorical head"),
            }
        }
        let mut mean = mean / self.num_members() as f32;
        temper(&mut mean, self.temperature);
        Ok(mean)
    }

    /// The same classifier with its posteriors tempered by `t` (see [`temper`]).
    pub fn with_temperature(mut self, t: f64) -> SymbolClassifier {
        self.temperature = t;
        self
    }

    pub fn temperature(&self) -> f64 {
        self.temperature
    }

    /// The most probable class of each row.
    pub fn predict(&self, x: ArrayView2<f32>) -> Result<Vec<usize>> {
        let p = self.posteriors(x)?;
        Ok(p.rows()
            .into_iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .fold((0, f32::MIN), |b, (i, &v)| if v > b.1 { (i, v) } else { b })
                    .0
            })
            .collect())
    }
}

/// One network fitted to standardised rows `z` from `seed`: Adam on minibatch cross-entropy.
fn train(
    policy: &MlpPolicy,
    z: ArrayView2<f32>,
    y: &[usize],
    cfg: &RecognizerConfig,
    seed: u64,
) -> Result<Vec<f32>> {
    let (n, d) = z.dim();
    let mut params = Policy::<f32>::init_params(policy, seed);
    let adam_cfg = AdamConfig {
        lr: cfg.lr,
        clip_norm: Some(10.0),
        ..AdamConfig::default()
    };
    let mut adam = adam_cfg.build(params.len())?;
    let mut rng = StdRng::seed_from_u64(seed ^ 0x5ec0_91e5);
    let mut order: Vec<usize> = (0..n).collect();
    let decay = (cfg.lr * cfg.weight_decay) as f32;
    for epoch in 0..cfg.epochs {
        for i in (1..n).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        for chunk in order.chunks(cfg.batch) {
            let b = chunk.len();
            let mut obs = Array3::zeros((1, b, d));
            let mut labels = Array2::zeros((1, b));
            for (k, &i) in chunk.iter().enumerate() {
                obs.slice_mut(s![0, k, ..]).assign(&z.row(i));
                labels[[0, k]] = y[i];
            }
            let batch = EpisodeBatch {
                obs,
                lengths: vec![1; b],
                legal: None,
                context: None,
            };
            let adv = Array2::from_elem((1, b), -1.0 / b as f32);
            let g = policy.gradients(
                &params,
                &batch,
                &Objective::LogProbAdvantage {
                    actions: &Actions::Discrete(labels),
                    advantages: &adv,
                },
                None,
            )?;
            if !g.loss.is_finite() || g.grad.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(format!(
                    "recognizer: non-finite loss or gradient in epoch {epoch}"
                )));
            }
            adam.step(&mut params, &g.grad)?;
            if decay > 0.0 {
                for p in params.iter_mut() {
                    *p -= decay * *p;
                }
            }
        }
    }
    Ok(params)
}

/// Classifier inputs and class ids of `symbols`, in order, with their `ink_dim` online
/// features (0: none).
pub fn symbol_rows<'a>(
    symbols: impl IntoIterator<Item = &'a Symbol>,
    hog_dim: usize,
    ink_dim: usize,
) -> Result<(Array2<f32>, Vec<usize>)> {
    let symbols: Vec<&Symbol> = symbols.into_iter().collect();
    let mut hog = Array2::zeros((symbols.len(), hog_dim));
    let mut geo = Array2::zeros((symbols.len(), GEOMETRY_DIM));
    let mut ink = Array2::zeros((symbols.len(), ink_dim));
    for (i, s) in symbols.iter().enumerate() {
        hog.row_mut(i)
            .assign(&ndarray::ArrayView1::from(&s.features[..hog_dim]));
        geo.row_mut(i)
            .assign(&ndarray::ArrayView1::from(&s.geometry[..]));
        if ink_dim > 0 {
            if s.ink.len() != ink_dim {
                return Err(Error::invalid(format!(
                    "recognizer: symbol {} has {} online features, expected {ink_dim}",
                    s.source_id,
                    s.ink.len()
                )));
            }
            ink.row_mut(i)
                .assign(&ndarray::ArrayView1::from(&s.ink[..]));
        }
    }
    let y = symbols.iter().map(|s| s.class_id).collect();
    Ok((inputs(hog.view(), geo.view(), ink.view())?, y))
}

/// The online feature columns a recognizer with `cfg` reads on `ds`: an error when it asks
/// for them and the dataset has none.
pub fn ink_dim_for(ds: &Dataset, cfg: &RecognizerConfig) -> Result<usize> {
    match (cfg.ink, ds.meta.ink_dim) {
        (false, _) => Ok(0),
        (true, 0) => Err(Error::invalid(format!(
            "dataset {} has no online pen features (prepared before them): import it again, \
             or set the recognizer's `ink = false`",
            ds.meta.name
        ))),
        (true, d) => Ok(d),
    }
}

/// [`symbol_rows`] of every symbol of `split`.
pub fn split_rows(ds: &Dataset, split: Split, ink_dim: usize) -> Result<(Array2<f32>, Vec<usize>)> {
    symbol_rows(
        ds.split(split).flat_map(|e| &e.symbols),
        ds.meta.hog_dim,
        ink_dim,
    )
}

/// Labelled symbols another prepared dataset lends a recognizer for `ds`
/// ([`RecognizerConfig::extra_data`]): its expressions that `ds` does not hold, their symbols
/// of `ds`'s classes relabelled into `ds`'s class list.
pub struct ExtraData {
    pub pool: Dataset,
    /// Index into `ds`'s classes of each pool class; `None` for classes `ds` lacks.
    class_map: Vec<Option<usize>>,
    /// Pool expressions `ds` does not hold, with the writer's presence in `ds`.
    usable: Vec<(usize, bool)>,
}

impl ExtraData {
    /// The pool `cfg` names for `ds`, checked against it; `None` when it names none.
    pub fn open(ds: &Dataset, cfg: &RecognizerConfig) -> Result<Option<ExtraData>> {
        let Some(path) = cfg.extra_data.as_deref() else {
            return Ok(None);
        };
        let pool = Dataset::open(path)
            .map_err(|e| Error::invalid(format!("recognizer extra_data {path}: {e}")))?;
        let (a, b) = (&ds.meta, &pool.meta);
        let mismatch = |what: &str| {
            Err(Error::invalid(format!(
                "recognizer extra_data {path}: its {what} differs from dataset {}'s",
                a.name
            )))
        };
        if (a.image_size, a.margin, a.stroke_width) != (b.image_size, b.margin, b.stroke_width) {
            return mismatch("rendering (image size, margin, stroke width)");
        }
        if a.hog != b.hog || a.hog_dim != b.hog_dim {
            return mismatch("HoG configuration");
        }
        if cfg.ink && a.ink_dim != b.ink_dim {
            return mismatch("online feature width");
        }
        let class_map = b
            .classes
            .iter()
            .map(|c| a.classes.iter().position(|d| d == c))
            .collect();
        let held: std::collections::HashSet<&str> =
            ds.expressions.iter().map(|e| e.id.as_str()).collect();
        let writers: std::collections::HashSet<&str> =
            ds.expressions.iter().map(|e| e.writer.as_str()).collect();
        let usable = pool
            .expressions
            .iter()
            .enumerate()
            .filter(|(_, e)| !held.contains(e.id.as_str()))
            .map(|(i, e)| (i, writers.contains(e.writer.as_str())))
            .collect();
        Ok(Some(ExtraData {
            pool,
            class_map,
            usable,
        }))
    }

    /// Pool expressions `ds` does not hold, each with whether its writer wrote in `ds`.
    pub fn candidates(&self) -> impl Iterator<Item = (&super::dataset::Expression, bool)> + '_ {
        self.usable
            .iter()
            .map(|&(i, in_ds)| (&self.pool.expressions[i], in_ds))
    }

    /// The pool expressions a fit that trains on `ds`'s expressions by `writers` may add:
    /// those by these writers, or by writers `ds` does not hold.
    pub fn expressions<'a>(
        &'a self,
        writers: &'a std::collections::HashSet<&str>,
    ) -> impl Iterator<Item = &'a super::dataset::Expression> + 'a {
        self.candidates()
            .filter(move |(e, in_ds)| !in_ds || writers.contains(e.writer.as_str()))
            .map(|(e, _)| e)
    }

    /// [`symbol_rows`] of those expressions' symbols of known classes, labelled in `ds`'s
    /// class list.
    pub fn rows(
        &self,
        writers: &std::collections::HashSet<&str>,
        ink_dim: usize,
    ) -> Result<(Array2<f32>, Vec<usize>)> {
        let symbols = self
            .expressions(writers)
            .flat_map(|e| &e.symbols)
            .filter(|s| self.class_map[s.class_id].is_some());
        let (x, y) = symbol_rows(symbols, self.pool.meta.hog_dim, ink_dim)?;
        let y = y
            .into_iter()
            .map(|c| self.class_map[c].expect("filtered to known classes"))
            .collect();
        Ok((x, y))
    }

    /// Training rows `x`, `y` followed by the pool's [`ExtraData::rows`] for `writers`.
    pub fn extend(
        &self,
        x: Array2<f32>,
        mut y: Vec<usize>,
        writers: &std::collections::HashSet<&str>,
        ink_dim: usize,
    ) -> Result<(Array2<f32>, Vec<usize>)> {
        let (xe, ye) = self.rows(writers, ink_dim)?;
        let x = ndarray::concatenate(Axis(0), &[x.view(), xe.view()])
            .map_err(|e| Error::invalid(format!("recognizer extra_data: {e}")))?;
        y.extend(ye);
        Ok((x, y))
    }
}

/// Fraction of `x`'s rows classified as `y`.
pub fn accuracy(clf: &SymbolClassifier, x: ArrayView2<f32>, y: &[usize]) -> Result<f64> {
    Ok(fraction_right(&clf.predict(x)?, y))
}

/// Fraction of predictions equal to their label.
pub fn fraction_right(predicted: &[usize], y: &[usize]) -> f64 {
    let right = predicted.iter().zip(y).filter(|(p, y)| p == y).count();
    right as f64 / y.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    /// Three classes of noisy prototypes in a 12-wide "HoG", with box sizes.
    fn blobs(n: usize, seed: u64) -> (Array2<f32>, Vec<usize>) {
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0f32, 0.3).unwrap();
        let mut x = Array2::zeros((n, 12 + SHAPE_DIM));
        let mut y = Vec::new();
        for i in 0..n {
            let c = i % 3;
            for j in 0..12 {
                let proto = if j % 3 == c { 1.0 } else { 0.0 };
                x[[i, j]] = proto + noise.sample(&mut rng);
            }
            x[[i, 12]] = 1.0;
            x[[i, 13]] = 1.0;
            y.push(c);
        }
        (x, y)
    }

    fn classes() -> Vec<String> {
        ["a", "b", "c"].map(String::from).to_vec()
    }

    fn small() -> RecognizerConfig {
        RecognizerConfig {
            hidden: vec![16],
            epochs: 20,
            ..RecognizerConfig::default()
        }
    }

    #[test]
    fn learns_separable_classes_and_is_seeded() {
        let (x, y) = blobs(300, 1);
        let clf = SymbolClassifier::fit(x.view(), &y, classes(), 0, &small(), 7).unwrap();
        let (xt, yt) = blobs(150, 2);
        let acc = accuracy(&clf, xt.view(), &yt).unwrap();
        assert!(acc > 0.95, "held-out accuracy {acc}");
        let p = clf.posteriors(xt.view()).unwrap();
        assert_eq!(p.dim(), (150, 3));
        for r in p.rows() {
            assert!((r.sum() - 1.0).abs() < 1e-5);
        }
        let again = SymbolClassifier::fit(x.view(), &y, classes(), 0, &small(), 7).unwrap();
        assert_eq!(again.params, clf.params, "same seed, same classifier");
        let other = SymbolClassifier::fit(x.view(), &y, classes(), 0, &small(), 8).unwrap();
        assert_ne!(other.params, clf.params);
        // A saved classifier predicts the same.
        let back: SymbolClassifier =
            serde_json::from_str(&serde_json::to_string(&clf).unwrap()).unwrap();
        assert_eq!(back.posteriors(xt.view()).unwrap(), p);
    }

    #[test]
    fn members_average_the_posteriors_of_networks_from_successive_seeds() {
        let (x, y) = blobs(150, 1);
        let (xt, _) = blobs(40, 2);
        let three = RecognizerConfig {
            members: 3,
            ..small()
        };
        let bag = SymbolClassifier::fit(x.view(), &y, classes(), 0, &three, 7).unwrap();
        assert_eq!(bag.num_members(), 3);
        let mut mean = Array2::<f32>::zeros((40, 3));
        for m in 0..3u64 {
            let one =
                SymbolClassifier::fit(x.view(), &y, classes(), 0, &small(), 7 + 7919 * m).unwrap();
            assert_eq!(one.num_members(), 1);
            mean += &one.posteriors(xt.view()).unwrap();
            if m == 0 {
                assert_eq!(
                    one.params, bag.params,
                    "member 0 is the one-network classifier"
                );
            }
        }
        mean /= 3.0;
        let got = bag.posteriors(xt.view()).unwrap();
        for (a, b) in got.iter().zip(&mean) {
            assert!((a - b).abs() < 1e-6);
        }
        let back: SymbolClassifier =
            serde_json::from_str(&serde_json::to_string(&bag).unwrap()).unwrap();
        assert_eq!(back.posteriors(xt.view()).unwrap(), got);
        let none = RecognizerConfig {
            members: 0,
            ..small()
        };
        assert!(none.validate().unwrap_err().to_string().contains("members"));
    }

    #[test]
    fn temperature_softens_posteriors_without_changing_their_order() {
        let (x, y) = blobs(150, 1);
        let (xt, _) = blobs(40, 2);
        let clf = SymbolClassifier::fit(x.view(), &y, classes(), 0, &small(), 7).unwrap();
        let sharp = clf.posteriors(xt.view()).unwrap();
        let mut same = sharp.clone();
        temper(&mut same, 1.0);
        assert_eq!(same, sharp, "temperature 1 leaves posteriors as they are");
        let json = serde_json::to_string(&clf).unwrap();
        assert!(
            !json.contains("temperature"),
            "untempered files are as before"
        );
        let soft_clf = clf.clone().with_temperature(4.0);
        let soft = soft_clf.posteriors(xt.view()).unwrap();
        let entropy = |r: ndarray::ArrayView1<f32>| -> f32 {
            r.iter().filter(|&&p| p > 0.0).map(|&p| -p * p.ln()).sum()
        };
        let argmax = |r: ndarray::ArrayView1<f32>| {
            (0..r.len()).max_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap()
        };
        let mut softer = 0;
        for (a, b) in sharp.rows().into_iter().zip(soft.rows()) {
            assert!((b.sum() - 1.0).abs() < 1e-5);
            assert_eq!(argmax(a), argmax(b));
            assert!(entropy(b) >= entropy(a) - 1e-6);
            softer += (entropy(b) > entropy(a) + 1e-3) as usize;
            // p^(1/4) renormalised, by hand.
            let z: f32 = a.iter().map(|p| p.powf(0.25)).sum();
            for (p, q) in a.iter().zip(b) {
                assert!((p.powf(0.25) / z - q).abs() < 1e-5);
            }
        }
        assert!(softer > 20, "{softer} of 40 rows softened");
        let back: SymbolClassifier =
            serde_json::from_str(&serde_json::to_string(&soft_clf).unwrap()).unwrap();
        assert_eq!(back.temperature(), 4.0);
        assert_eq!(back.posteriors(xt.view()).unwrap(), soft);
        for t in [0.0, -1.0, f64::NAN] {
            let bad = RecognizerConfig {
                temperature: Temperature::Fixed(t),
                ..small()
            };
            assert!(bad
                .validate()
                .unwrap_err()
                .to_string()
                .contains("temperature"));
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let (x, y) = blobs(30, 1);
        let fit = |x: ArrayView2<f32>, y: &[usize], cfg: &RecognizerConfig| {
            SymbolClassifier::fit(x, y, classes(), 0, cfg, 1)
                .unwrap_err()
                .to_string()
        };
        assert!(fit(x.view(), &y[..10], &small()).contains("labels"));
        let mut wrong = y.clone();
        wrong[4] = 3;
        assert!(fit(x.view(), &wrong, &small()).contains("label 3"));
        let mut nan = x.clone();
        nan[[2, 2]] = f32::NAN;
        assert!(fit(nan.view(), &y, &small()).contains("not finite"));
        let zero = RecognizerConfig {
            epochs: 0,
            ..small()
        };
        assert!(fit(x.view(), &y, &zero).contains("epochs"));
        let clf = SymbolClassifier::fit(x.view(), &y, classes(), 0, &small(), 1).unwrap();
        let narrow = Array2::<f32>::zeros((2, 5));
        assert!(clf.posteriors(narrow.view()).is_err());
        let geometry = Array2::<f32>::zeros((3, 5));
        assert!(inputs(narrow.view(), geometry.view(), Array2::zeros((3, 0)).view()).is_err());
    }

    /// Rows `softmax(sharpness * z)` for random logits `z`, and labels drawn from
    /// `softmax(z)`: posteriors overconfident by exactly `sharpness`.
    fn overconfident(n: usize, sharpness: f32, seed: u64) -> (Array2<f32>, Vec<usize>) {
        use rand::RngExt;
        let mut rng = StdRng::seed_from_u64(seed);
        let logit = Normal::new(0.0f32, 1.5).unwrap();
        let k = 6;
        let mut p = Array2::zeros((n, k));
        let mut y = Vec::new();
        for i in 0..n {
            let z: Vec<f32> = (0..k).map(|_| logit.sample(&mut rng)).collect();
            let softmax = |a: f32| {
                let e: Vec<f32> = z.iter().map(|&v| (a * v).exp()).collect();
                let sum: f32 = e.iter().sum();
                e.into_iter().map(move |v| v / sum)
            };
            let u: f32 = rng.random();
            let mut acc = 0.0;
            let label = softmax(1.0)
                .position(|q| {
                    acc += q;
                    u < acc
                })
                .unwrap_or(k - 1);
            y.push(label);
            for (j, v) in softmax(sharpness).enumerate() {
                p[[i, j]] = v;
            }
        }
        (p, y)
    }

    #[test]
    fn fitted_temperature_undoes_a_known_overconfidence() {
        for (sharpness, seed) in [(3.0f32, 1), (1.0, 2), (0.5, 3)] {
            let (p, y) = overconfident(4000, sharpness, seed);
            let t = fit_temperature(p.view(), &y).unwrap();
            assert!(
                (t / sharpness as f64 - 1.0).abs() < 0.1,
                "posteriors sharpened {sharpness}x give T = {t}"
            );
            let best = tempered_nll(p.view(), &y, t);
            for other in [t * 0.8, t * 1.25, 1.0] {
                assert!(best <= tempered_nll(p.view(), &y, other) + 1e-12);
            }
            // The NLL is that of the tempered rows, computed by hand.
            let mut q = p.clone();
            temper(&mut q, t);
            let by_hand: f64 = y
                .iter()
                .enumerate()
                .map(|(i, &c)| -(q[[i, c]] as f64).ln())
                .sum::<f64>()
                / y.len() as f64;
            assert!((best - by_hand).abs() < 1e-4, "{best} against {by_hand}");
        }
        // A zero probability on the label costs 1e-30, not infinity.
        let p = ndarray::array![[1.0f32, 0.0], [0.5, 0.5]];
        let nll = tempered_nll(p.view(), &[1, 0], 1.0);
        assert!(nll.is_finite() && nll > 30.0);
        let t = fit_temperature(p.view(), &[1, 0]).unwrap();
        assert!(
            (t / TEMPERATURE_RANGE.1 - 1.0).abs() < 1e-6,
            "one sure miss pushes T to the bound, got {t}"
        );
        assert!(fit_temperature(p.view(), &[1]).is_err());
        assert!(fit_temperature(p.view(), &[1, 2]).is_err());
    }

    #[test]
    fn temperature_reads_a_number_or_auto() {
        let read = |text: &str| toml::from_str::<RecognizerConfig>(text);
        assert_eq!(
            read("temperature = 2.5").unwrap().temperature,
            Temperature::Fixed(2.5)
        );
        assert_eq!(
            read("temperature = 3").unwrap().temperature,
            Temperature::Fixed(3.0)
        );
        assert_eq!(
            read("temperature = \"auto\"").unwrap().temperature,
            Temperature::Auto
        );
        let err = read("temperature = \"hot\"").unwrap_err().to_string();
        assert!(err.contains("a number or \"auto\""), "{err}");
        let auto = RecognizerConfig {
            temperature: Temperature::Auto,
            ..RecognizerConfig::default()
        };
        let json = serde_json::to_string(&auto).unwrap();
        assert_eq!(
            serde_json::from_str::<RecognizerConfig>(&json).unwrap(),
            auto
        );
        assert!(auto.validate().is_ok());
        assert_eq!(auto.fit_settings(), RecognizerConfig::default());
        // "auto" is the default: a config without the key reads as it, and the default is
        // left out when written, so cache keys of fits made before it are unchanged. A given
        // T, 1 included, is written out and read back, and shares the fit settings.
        assert_eq!(read("epochs = 3").unwrap().temperature, Temperature::Auto);
        let default = serde_json::to_string(&RecognizerConfig::default()).unwrap();
        assert!(!default.contains("temperature"), "{default}");
        for (t, written) in [(2.5, "2.5"), (1.0, "1.0")] {
            let fixed = RecognizerConfig {
                temperature: Temperature::Fixed(t),
                ..RecognizerConfig::default()
            };
            let json = serde_json::to_string(&fixed).unwrap();
            assert!(
                json.contains(&format!("\"temperature\":{written}")),
                "{json}"
            );
            let back: RecognizerConfig = serde_json::from_str(&json).unwrap();
            assert_eq!(back, fixed);
            assert_eq!(fixed.fit_settings(), RecognizerConfig::default());
        }
        assert_eq!(Temperature::UNTEMPERED, Temperature::Fixed(1.0));
    }
}
