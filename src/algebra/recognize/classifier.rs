//! The trained classifier: input standardisation, a ReLU MLP (or several, averaged) fitted with
//! Adam on minibatch cross-entropy, its posteriors and predictions.

use ndarray::{s, Array2, ArrayView2, Axis};
use serde::{Deserialize, Serialize};

use super::config::RecognizerConfig;
use super::conv;
use super::inputs::{inputs_with, standardisation, standardised, Columns, SHAPE_DIM};
use super::mlp_fit::train;
use super::neighbours::NeighbourStage;
use super::scoring::{fraction_right, most_probable};
use super::temperature::temper;
use crate::error::{Error, Result};
use crate::nn::convnet::ConvNetConfig;
use crate::nn::{
    Activation, DistBatch, EpisodeBatch, HeadConfig, MlpPolicy, MlpPolicyConfig, Policy,
};

fn is_one(t: &f64) -> bool {
    *t == 1.0
}

fn one() -> f64 {
    1.0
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
    /// The convolutional network, when its inputs end with a raster (`size * size` columns,
    /// after the online features) and `network` is unused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    conv: Option<ConvNetConfig>,
    /// Whether its rows hold the neighbour geometry after the box shape.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    context: bool,
    /// The second stage over the posteriors of each symbol's neighbours, when fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    neighbours: Option<NeighbourStage>,
}

impl SymbolClassifier {
    /// Trains on rows `x` (from [`inputs`]: the online features' `ink_dim` columns, then,
    /// for a convolutional recognizer, a `raster x raster` image's) labelled `y` (indices into
    /// `classes`).
    pub fn fit(
        x: ArrayView2<f32>,
        y: &[usize],
        classes: Vec<String>,
        cols: Columns,
        cfg: &RecognizerConfig,
        seed: u64,
    ) -> Result<SymbolClassifier> {
        cfg.validate()?;
        let Columns {
            ink: ink_dim,
            raster,
            context,
        } = cols;
        if cfg.conv.is_some() != (raster > 0) {
            return Err(Error::invalid(format!(
                "recognizer: {} with {raster}-pixel rasters",
                if cfg.conv.is_some() {
                    "a conv net"
                } else {
                    "an MLP"
                }
            )));
        }
        let pixels = raster * raster;
        let (n, d) = x.dim();
        let d = d.checked_sub(pixels).ok_or_else(|| {
            Error::invalid(format!(
                "recognizer: {d} inputs cannot end with {pixels} pixels"
            ))
        })?;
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
        let (x, px) = (x.slice(s![.., ..d]), x.slice(s![.., d..]));
        let (mean, scale) = standardisation(x);
        let n_classes = classes.len();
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
            mean,
            scale,
            params: Vec::new(),
            more: Vec::new(),
            network,
            ink_dim,
            temperature: 1.0,
            context,
            neighbours: None,
            conv: cfg
                .conv
                .as_ref()
                .map(|c| conv::network(cfg, c, raster, d, ink_dim, n_classes))
                .transpose()?,
        };
        let net = clf.conv.as_ref().map(|c| c.build()).transpose()?;
        if let Some(c) = &clf.conv {
            // Before the parameters and the minibatch buffers are allocated.
            let what = format!(
                "recognizer.conv.channels = {:?} with recognizer.batch = {}: training",
                c.channels, cfg.batch
            );
            let needed = c.training_bytes(cfg.batch);
            crate::process::check_fits(&what, needed, crate::process::available_memory())?;
        }
        let z = clf.standardise(x);
        for m in 0..cfg.members {
            // Member 0 keeps the seed, so one member is the classifier of before.
            let seed = seed.wrapping_add(7919 * m as u64);
            let params = match (&net, &cfg.conv) {
                (Some(net), Some(c)) => conv::train(net, z.view(), px, y, cfg, c, seed)?,
                _ => train(&policy, z.view(), y, cfg, seed)?,
            };
            if m == 0 {
                clf.params = params;
            } else {
                clf.more.push(params);
            }
        }
        Ok(clf)
    }

    /// Standardised copy in row-major layout (see [`standardised`]).
    fn standardise(&self, x: ArrayView2<f32>) -> Array2<f32> {
        standardised(x, &self.mean, &self.scale)
    }

    pub fn input_dim(&self) -> usize {
        self.mean.len() + self.raster() * self.raster()
    }

    /// Side of the raster its inputs end with (0: none, an MLP).
    pub fn raster(&self) -> usize {
        self.conv.as_ref().map_or(0, |c| c.size)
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
    /// must have its width otherwise; so for `raster` (the symbols' images, `n x 0` when
    /// absent), which only a convolutional recognizer reads.
    pub fn inputs_for(
        &self,
        hog: ArrayView2<f32>,
        geometry: ArrayView2<f32>,
        ink: ArrayView2<f32>,
        raster: ArrayView2<f32>,
    ) -> Result<Array2<f32>> {
        if self.ink_dim > 0 && ink.ncols() != self.ink_dim {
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
        let x = inputs_with(
            hog,
            geometry,
            ink.slice(s![.., ..self.ink_dim]),
            self.context,
        )?;
        let pixels = self.raster() * self.raster();
        if pixels == 0 {
            return Ok(x);
        }
        if raster.ncols() != pixels || raster.nrows() != x.nrows() {
            return Err(Error::invalid(format!(
                "the recognizer reads {0}x{0} symbol rasters, the data has {1} rows of {2} pixels",
                self.raster(),
                raster.nrows(),
                raster.ncols()
            )));
        }
        ndarray::concatenate(Axis(1), &[x.view(), raster])
            .map_err(|e| Error::invalid(format!("recognizer: {e}")))
    }

    /// Class posteriors, one row per input row. With a neighbour stage the rows must be one
    /// expression's, in x order (the stage reads each symbol's neighbours); see
    /// [`SymbolClassifier::row_posteriors`] and [`SymbolClassifier::finish`] for many at once.
    pub fn posteriors(&self, x: ArrayView2<f32>) -> Result<Array2<f32>> {
        let p = self.row_posteriors(x)?;
        self.finish(p)
    }

    /// The first stage's posteriors, untempered: each row on its own, so that rows of many
    /// expressions may go at once.
    pub fn row_posteriors(&self, x: ArrayView2<f32>) -> Result<Array2<f32>> {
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
        if let Some(cfg) = &self.conv {
            return self.conv_posteriors(cfg, x);
        }
        let policy: MlpPolicy = self.network.build()?;
        self.check_members(Policy::<f32>::num_params(&policy))?;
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
        Ok(mean / self.num_members() as f32)
    }

    /// One expression's first-stage posteriors (in x order) through the neighbour stage, if
    /// any, then tempered: what [`SymbolClassifier::posteriors`] returns.
    pub fn finish(&self, first: Array2<f32>) -> Result<Array2<f32>> {
        let mut p = match &self.neighbours {
            Some(stage) => stage.apply(first.view())?,
            None => first,
        };
        temper(&mut p, self.temperature);
        Ok(p)
    }

    /// The same classifier with `stage` as its second stage.
    pub fn with_neighbours(mut self, stage: NeighbourStage) -> SymbolClassifier {
        self.neighbours = Some(stage);
        self
    }

    /// Whether it reads each symbol's neighbours' posteriors (its rows must then be one
    /// expression's).
    pub fn reads_neighbours(&self) -> bool {
        self.neighbours.is_some()
    }

    /// Error unless every member has the `need` parameters of its network.
    fn check_members(&self, need: usize) -> Result<()> {
        if let Some(bad) = self.members().find(|p| p.len() != need) {
            return Err(Error::invalid(format!(
                "recognizer has {} parameters, its network needs {need}",
                bad.len()
            )));
        }
        Ok(())
    }

    fn conv_posteriors(&self, cfg: &ConvNetConfig, x: ArrayView2<f32>) -> Result<Array2<f32>> {
        let net = cfg.build()?;
        self.check_members(net.num_params())?;
        let d = self.mean.len();
        let z = self.standardise(x.slice(s![.., ..d]));
        let px = x.slice(s![.., d..]);
        let mut mean = Array2::zeros((x.nrows(), self.classes.len()));
        // In chunks, so that the patch matrices of a whole dataset are never held at once.
        const CHUNK: usize = 512;
        for start in (0..x.nrows()).step_by(CHUNK) {
            let r = start..(start + CHUNK).min(x.nrows());
            let mut m = mean.slice_mut(s![r.clone(), ..]);
            for params in self.members() {
                let p = net.probabilities(
                    params,
                    px.slice(s![r.clone(), ..]),
                    z.slice(s![r.clone(), ..]),
                )?;
                m += &p;
            }
        }
        Ok(mean / self.num_members() as f32)
    }

    /// The same classifier with its posteriors tempered by `t` (see [`temper`]).
    pub fn with_temperature(mut self, t: f64) -> SymbolClassifier {
        self.temperature = t;
        self
    }

    pub fn temperature(&self) -> f64 {
        self.temperature
    }

    /// [`SymbolClassifier::finish`] of each of consecutive expressions whose first-stage
    /// posteriors `first` holds ([`SymbolClassifier::row_posteriors`] of their rows, run over
    /// all of them at once), `lengths[e]` rows each.
    pub fn finish_each(
        &self,
        first: ArrayView2<f32>,
        lengths: &[usize],
    ) -> Result<Vec<Array2<f32>>> {
        if lengths.iter().sum::<usize>() != first.nrows() {
            return Err(Error::invalid(format!(
                "recognizer: {} rows for expressions of {} symbols",
                first.nrows(),
                lengths.iter().sum::<usize>()
            )));
        }
        let mut at = 0;
        lengths
            .iter()
            .map(|&n| {
                at += n;
                self.finish(first.slice(s![at - n..at, ..]).to_owned())
            })
            .collect()
    }

    /// The most probable class of each row (of one expression, with a neighbour stage).
    pub fn predict(&self, x: ArrayView2<f32>) -> Result<Vec<usize>> {
        Ok(most_probable(self.posteriors(x)?.view()))
    }
}

/// Fraction of `x`'s rows classified as `y`.
pub fn accuracy(clf: &SymbolClassifier, x: ArrayView2<f32>, y: &[usize]) -> Result<f64> {
    Ok(fraction_right(&clf.predict(x)?, y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algebra::recognize::config::Temperature;
    use crate::algebra::recognize::inputs;
    use rand::rngs::StdRng;
    use rand::SeedableRng;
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
        let clf = SymbolClassifier::fit(x.view(), &y, classes(), Columns::default(), &small(), 7)
            .unwrap();
        let (xt, yt) = blobs(150, 2);
        let acc = accuracy(&clf, xt.view(), &yt).unwrap();
        assert!(acc > 0.95, "held-out accuracy {acc}");
        let p = clf.posteriors(xt.view()).unwrap();
        assert_eq!(p.dim(), (150, 3));
        for r in p.rows() {
            assert!((r.sum() - 1.0).abs() < 1e-5);
        }
        let again = SymbolClassifier::fit(x.view(), &y, classes(), Columns::default(), &small(), 7)
            .unwrap();
        assert_eq!(again.params, clf.params, "same seed, same classifier");
        let other = SymbolClassifier::fit(x.view(), &y, classes(), Columns::default(), &small(), 8)
            .unwrap();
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
        let bag =
            SymbolClassifier::fit(x.view(), &y, classes(), Columns::default(), &three, 7).unwrap();
        assert_eq!(bag.num_members(), 3);
        let mut mean = Array2::<f32>::zeros((40, 3));
        for m in 0..3u64 {
            let one = SymbolClassifier::fit(
                x.view(),
                &y,
                classes(),
                Columns::default(),
                &small(),
                7 + 7919 * m,
            )
            .unwrap();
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
        let clf = SymbolClassifier::fit(x.view(), &y, classes(), Columns::default(), &small(), 7)
            .unwrap();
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
            SymbolClassifier::fit(x, y, classes(), Columns::default(), cfg, 1)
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
        let clf = SymbolClassifier::fit(x.view(), &y, classes(), Columns::default(), &small(), 1)
            .unwrap();
        let narrow = Array2::<f32>::zeros((2, 5));
        assert!(clf.posteriors(narrow.view()).is_err());
        let geometry = Array2::<f32>::zeros((3, 5));
        assert!(inputs(narrow.view(), geometry.view(), Array2::zeros((3, 0)).view()).is_err());
    }
}
