//! Training hyperparameters, validated once before training into a [`CheckedConfig`].

use super::policy::PolicyKind;
use crate::algebra::recognize::RecognizerConfig;
use crate::error::{Error, Result};
use crate::nn::{AdamConfig, Damping, NaturalConfig, NaturalGradient, Solver};
use crate::parsing::task::FeatureOverrides;
use serde::{Deserialize, Serialize};

/// The learning algorithms (the paper's AggreVaTeD and its baselines).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// AggreVaTeD with the full-information gradient (Eq. 7) and Adam.
    Aggrevated,
    /// AggreVaTeD preconditioned by the Fisher of the K trajectories, KL-bounded step.
    AggrevatedNatural,
    /// Behaviour cloning on the expert's own trajectories.
    Sl,
    /// Behaviour cloning, then REINFORCE from the cloned policy.
    SlRl,
    /// REINFORCE from scratch with the episode cost and a baseline.
    Rl,
    /// DAgger: aggregate learner-visited states labelled by the expert, retrain.
    Dagger,
    /// Uniformly random legal actions.
    Random,
}

impl Algo {
    pub fn name(self) -> &'static str {
        match self {
            Algo::Aggrevated => "aggrevated",
            Algo::AggrevatedNatural => "aggrevated-natural",
            Algo::Sl => "sl",
            Algo::SlRl => "sl-rl",
            Algo::Rl => "rl",
            Algo::Dagger => "dagger",
            Algo::Random => "random",
        }
    }
}

/// Roll-in mixture weight of the expert at iteration n: `initial * decay^n` (-> 0).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlphaSchedule {
    pub initial: f64,
    pub decay: f64,
}

impl AlphaSchedule {
    pub fn at(&self, iteration: usize) -> f64 {
        self.initial * self.decay.powi(iteration as i32)
    }
}

/// Everything that defines a training run besides the data (with the seed, a run is
/// reproducible from it). Unknown keys in a config file are errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    pub algo: Algo,
    pub policy: PolicyKind,
    pub iterations: usize,
    /// Trajectories per iteration (K).
    pub episodes: usize,
    pub seed: u64,
    /// Threads for the run: roll-ins and evaluation, and the pool of Rayon's loops
    /// (`train::with_threads`).
    pub threads: usize,
    /// Expert weight in the roll-in of AggreVaTeD and DAgger.
    pub alpha: AlphaSchedule,
    /// Entropy bonus tau of AggreVaTeD's objective, sum_a pi A - tau H(pi) (0: the paper's
    /// Eq. 7 exactly). Default 0.2: without it the softmax saturates on wrong actions (seq2seq
    /// on the synthetic set, 200 iterations: test UAS 0.693 without, 0.832 with). The bilstm
    /// policy on crohme-equations (4 steps, seeds 1-3) has the same mean validation UAS at 0.2
    /// and 0.4 (0.931), and 0.928 at 0.1; test UAS 0.900 / 0.917 / 0.904.
    pub entropy: f64,
    pub adam: AdamConfig,
    /// Decoupled weight decay (AdamW): after each Adam step every parameter shrinks by
    /// `lr * weight_decay`. 0: none. On crohme-equations (the table's seq2seq, seeds 1-3) 0.1
    /// gives test UAS 0.889 / 0.909 / 0.904 against 0.884 / 0.897 / 0.899 (validation 0.894
    /// against 0.897); with `lr_final = 0.1` and 500 iterations 0.899 / 0.909 / 0.927
    /// (validation 0.904), against 0.899 / 0.909 / 0.897 without it (0.902). Not checked by
    /// cross-validation, so not the default.
    pub weight_decay: f64,
    /// Adam of the REINFORCE phase (RL, SL-RL), usually with a smaller step.
    pub rl_adam: AdamConfig,
    pub natural: NaturalConfig,
    /// SL-RL: iterations of behaviour cloning before REINFORCE.
    pub sl_iterations: usize,
    /// DAgger: gradient steps on the aggregated data per iteration.
    pub dagger_steps: usize,
    /// Adam steps of regular AggreVaTeD per iteration on the iteration's states (the paper: 1).
    /// On crohme-equations, seq2seq (250 iterations, seeds 1-3) gets test UAS 0.887 with one
    /// step and 0.898 with four, but MLP[1000] at the same learning rate diverges with four.
    pub aggrevated_steps: usize,
    /// KL-bounded steps of natural-gradient AggreVaTeD per iteration on the iteration's states
    /// (the paper: 1), each with the gradient and Fisher at the current parameters (the log's
    /// `kl` is their sum, `grad_norm` the first step's). On
    /// crohme-equations (seq2seq, 250 iterations, seeds 1-3) 4 steps learn faster (validation
    /// UAS at iteration 60: 0.844 / 0.849 / 0.811 against 0.741 / 0.699 / 0.717) and end higher on
    /// validation (0.885 against 0.868) but not on test (0.849 against 0.851), at about 4x the
    /// time per iteration.
    #[serde(skip_serializing_if = "is_one")]
    pub natural_steps: usize,
    /// Evaluate on validation and test every this many iterations (and at the end).
    pub eval_every: usize,
    /// Polyak averaging: when set to a decay beta in (0, 1), the policy evaluated, selected and
    /// returned is the exponential moving average of the iterates, a <- beta a + (1 - beta) theta
    /// (the learner itself steps theta as before). 0: the iterate itself (the paper). On
    /// crohme-equations (seq2seq, 4 AggreVaTeD steps, 250 iterations, seeds 1-3) beta 0.97 gave
    /// test UAS 0.897 / 0.892 / 0.907 against 0.897 / 0.909 / 0.887 without: no gain on average.
    pub average: f64,
    /// Learning-rate schedule of every Adam learner: a cosine from the configured rate at
    /// iteration 1 to `lr_final` times it at the last iteration. 1: constant (the paper).
    /// Writer cross-validation of seq2seq AggreVaTeD on crohme-equations (the table's config,
    /// seeds 1-3): 0.1 raises the pooled UAS in every seed, 0.823 / 0.843 / 0.834 to 0.832 /
    /// 0.850 / 0.841; on the 40-expression test split the mean stays 0.898.
    pub lr_final: f64,
    /// Inverted dropout on the policy's inputs (observation features and the encoder's input
    /// sequence; not a seq2seq policy's pointer positions) in the Adam updates of AggreVaTeD,
    /// SL and DAgger: each value is zeroed with this probability and the rest scaled by
    /// 1 / (1 - p), with a fresh seeded mask per step. Rollouts, the natural gradient and
    /// evaluation read clean inputs. 0: none (the paper). Tried because seq2seq fits
    /// crohme-equations' 321 training expressions almost exactly (0.2 wrong heads per
    /// expression late in training) while validation UAS stays near 0.9; it lowers both: the
    /// table's seq2seq (seeds 1-3) gets test UAS 0.869 / 0.869 / 0.884 at 0.2 against 0.897 /
    /// 0.909 / 0.887 (validation 0.885 against 0.892), 0.854 at 0.4 (seed 1); with gold
    /// classes 0.914 at 0.2 and 0.899 at 0.4, against 0.922.
    #[serde(skip_serializing_if = "is_zero")]
    pub input_dropout: f64,
    /// Parsing, beyond the paper: each training episode reads its expression's geometry
    /// perturbed by this scale (`learn::parsing::GeometryJitter`: the whole expression
    /// stretched by up to `exp(j)` along each axis, each symbol resized by up to `exp(j / 2)`
    /// and moved by up to `j / 2` median symbol heights), as another writer might have laid it
    /// out. Evaluation reads the data as it is. 0: none. On crohme-equations (the table's
    /// seq2seq, seeds 1-3) 0.3 gives writer cross-validation UAS 0.845 against 0.842 and test
    /// UAS 0.909 against 0.909 (0.901 at 0.1); bilstm test 0.913 against 0.912. With
    /// `lr_final = 0.1` and 500 iterations as well, cross-validation gives 0.856 (test 0.904).
    #[serde(skip_serializing_if = "is_zero")]
    pub geometry_jitter: f64,
    /// Parsing, beyond the paper: each training episode reads each symbol's appearance, with
    /// this probability, from a training symbol of the same gold class drawn at random
    /// (`learn::parsing::AppearanceResample`), as the recognizer saw another writing of it: the
    /// parser otherwise sees the same posteriors for an expression in every episode, and fits
    /// them. Evaluation reads the data as it is. 0: none. On crohme-equations, seq2seq with
    /// the bilstm rows' settings and labels: 0.6 gives writer cross-validation UAS 0.889
    /// against 0.882 (seeds 1-3, higher in each) and test UAS 0.926 against 0.920 (0.3: 0.914;
    /// validation 0.922 either way against 0.915).
    #[serde(skip_serializing_if = "is_zero")]
    pub appearance_resample: f64,
    /// Parsing, beyond the paper: other item counts than `--features`', the transition taken
    /// last (`[features] stack = 1`, `buffer = 6`, `previous_action = true`), and a labelled
    /// parser that reads its items' relations (`labels = true`). Left out when empty, as
    /// `input_dropout`. Measured on crohme-equations (seq2seq with `aggrevated_steps = 4`,
    /// seeds 1-3, validation / test UAS against 0.896 / 0.909 unlabelled): `previous_action`
    /// 0.895 / 0.903; `labels` 0.912 / 0.907, and under writer cross-validation 0.857 against
    /// 0.842; the MLP with `labels` 0.917 / 0.928 against 0.907 on test.
    #[serde(skip_serializing_if = "FeatureOverrides::is_empty")]
    pub features: FeatureOverrides,
    /// Parsing: the symbol recognizer whose posteriors `--appearance posterior|both` reads.
    pub recognizer: RecognizerConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            algo: Algo::Aggrevated,
            policy: PolicyKind::Seq2Seq {
                hidden: 64,
                attention: false,
            },
            iterations: 200,
            episodes: 50,
            seed: 1,
            threads: 2,
            alpha: AlphaSchedule {
                initial: 1.0,
                decay: 0.8,
            },
            entropy: 0.2,
            adam: AdamConfig {
                lr: 3e-3,
                clip_norm: Some(10.0),
                ..AdamConfig::default()
            },
            weight_decay: 0.0,
            rl_adam: AdamConfig {
                lr: 1e-3,
                clip_norm: Some(10.0),
                ..AdamConfig::default()
            },
            // lambda 1 (with the diagonal damping): natural seq2seq on crohme-equations, seeds
            // 1-3, validation / test UAS 0.865 / 0.859 against 0.844 / 0.845 at 0.01; 0.873 /
            // 0.838 at 10, 0.841 / 0.842 at 0.1; MLP[1000] seed 1 0.890 / 0.874 against 0.895 /
            // 0.877. The K-rank Fisher is a poor estimate; more damping leans on its diagonal.
            // max_kl 0.02: validation is still rising at 250 iterations, but larger steps do
            // worse (natural seq2seq, seeds 1 / 2, validation 0.862 / 0.860 at 0.02, 0.825 /
            // 0.792 at 0.05, 0.743 / 0.735 at 0.1).
            natural: NaturalConfig {
                lambda: 1.0,
                max_kl: 0.02,
                solver: Solver::Woodbury,
                line_search: 10,
                expand: false,
                damping: Damping::Diagonal,
            },
            sl_iterations: 20,
            dagger_steps: 20,
            aggrevated_steps: 1,
            natural_steps: 1,
            eval_every: 1,
            average: 0.0,
            lr_final: 1.0,
            input_dropout: 0.0,
            geometry_jitter: 0.0,
            appearance_resample: 0.0,
            features: FeatureOverrides::default(),
            recognizer: RecognizerConfig::default(),
        }
    }
}

/// Left out of serialised configs at its default, so that the model files and cache keys of
/// configs from before the key existed stay the same.
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// As [`is_zero`], for counts whose default is 1.
fn is_one(v: &usize) -> bool {
    *v == 1
}

/// A validated [`TrainConfig`]; only [`TrainConfig::check`] makes one.
#[derive(Clone, Debug)]
pub struct CheckedConfig {
    config: TrainConfig,
    pub(crate) natural: NaturalGradient,
}

impl CheckedConfig {
    pub fn get(&self) -> &TrainConfig {
        &self.config
    }

    /// The learning-rate schedule's factor at iteration `n` (1 ..= iterations).
    pub fn lr_factor(&self, n: usize) -> f64 {
        let f = self.config.lr_final;
        if f == 1.0 {
            return 1.0;
        }
        let last = self.config.iterations.max(2) - 1;
        let t = (n.saturating_sub(1) as f64 / last as f64).min(1.0);
        f + (1.0 - f) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
    }

    /// The per-step weight decay fraction for an optimizer with `adam`'s learning rate.
    pub fn decay(&self, adam: &AdamConfig) -> f64 {
        self.config.weight_decay * adam.lr
    }
}

impl std::ops::Deref for CheckedConfig {
    type Target = TrainConfig;
    fn deref(&self) -> &TrainConfig {
        &self.config
    }
}

/// Sections of settings structs that a config file may give in part (see
/// [`TrainConfig::from_toml`]). `[policy]` and `[natural.solver]` are tagged by `kind`, whose
/// other keys depend on it, so they are read whole; `[recognizer]` fills its own gaps.
const PARTIAL_SECTIONS: [&str; 4] = ["adam", "rl_adam", "natural", "alpha"];

impl TrainConfig {
    /// Whether `algo` reads the config's top-level `key` (a report lists only the settings that
    /// took effect). Keys it does not know are taken to apply.
    pub fn algo_reads(algo: Algo, key: &str) -> bool {
        use Algo::*;
        let adam = matches!(algo, Aggrevated | Sl | SlRl | Dagger);
        match key {
            "adam" | "input_dropout" => adam,
            "weight_decay" | "lr_final" => adam || algo == Rl,
            "rl_adam" => matches!(algo, Rl | SlRl),
            "natural" | "natural_steps" => algo == AggrevatedNatural,
            "aggrevated_steps" => algo == Aggrevated,
            "entropy" => matches!(algo, Aggrevated | AggrevatedNatural),
            "alpha" => matches!(algo, Aggrevated | AggrevatedNatural | Dagger),
            "sl_iterations" => algo == SlRl,
            "dagger_steps" => algo == Dagger,
            "episodes"
            | "eval_every"
            | "average"
            | "geometry_jitter"
            | "appearance_resample"
            | "features" => algo != Random,
            _ => true,
        }
    }

    /// Reads a TOML config. Missing keys take the defaults, in sections too: `[adam] lr =
    /// 0.01` keeps the default's gradient clipping, `[natural] max_kl = 0.05` its damping and
    /// solver (these sections' keys were all required before).
    pub fn from_toml(text: &str) -> std::result::Result<TrainConfig, toml::de::Error> {
        let mut table: toml::Table = toml::from_str(text)?;
        let defaults = toml::Table::try_from(TrainConfig::default())
            .expect("the default config serializes to TOML");
        for key in PARTIAL_SECTIONS {
            if let (Some(toml::Value::Table(given)), Some(toml::Value::Table(default))) =
                (table.get_mut(key), defaults.get(key))
            {
                for (k, v) in default {
                    given.entry(k.clone()).or_insert_with(|| v.clone());
                }
            }
        }
        TrainConfig::deserialize(toml::Value::Table(table)).map_err(|merged| {
            // Errors read from the text itself say where; one about a key filled in above
            // cannot be, so it keeps the merged reading's message.
            match toml::from_str::<TrainConfig>(text) {
                Err(e) if !e.message().starts_with("missing field") => e,
                _ => merged,
            }
        })
    }

    /// Validates every hyperparameter once, before training.
    pub fn check(self) -> Result<CheckedConfig> {
        let bad = |m: String| Err(Error::invalid(format!("config: {m}")));
        if self.iterations == 0 {
            return bad("iterations must be at least 1".into());
        }
        if self.episodes == 0 {
            return bad("episodes (K) must be at least 1".into());
        }
        if self.threads == 0 {
            return bad("threads must be at least 1".into());
        }
        if self.eval_every == 0 {
            return bad("eval_every must be at least 1".into());
        }
        let a = self.alpha;
        if !(0.0..=1.0).contains(&a.initial) || !(0.0..=1.0).contains(&a.decay) {
            return bad(format!(
                "alpha initial {} and decay {} must be in [0, 1]",
                a.initial, a.decay
            ));
        }
        let f = self.features;
        for (name, n) in [("stack", f.stack), ("buffer", f.buffer), ("arcs", f.arcs)] {
            if let Some(n) = n.filter(|&n| n > FeatureOverrides::MAX_ITEMS) {
                return bad(format!(
                    "features.{name} must be at most {}, got {n}",
                    FeatureOverrides::MAX_ITEMS
                ));
            }
        }
        if !(self.input_dropout >= 0.0 && self.input_dropout < 1.0) {
            return bad(format!(
                "input_dropout must be in [0, 1), got {}",
                self.input_dropout
            ));
        }
        if !(self.lr_final > 0.0 && self.lr_final <= 1.0) {
            return bad(format!("lr_final must be in (0, 1], got {}", self.lr_final));
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad(format!(
                "weight_decay must be finite and >= 0, got {}",
                self.weight_decay
            ));
        }
        if self.weight_decay * self.adam.lr.max(self.rl_adam.lr) >= 1.0 {
            return bad(format!(
                "weight_decay {} times the learning rate must stay below 1",
                self.weight_decay
            ));
        }
        if !(self.entropy.is_finite() && self.entropy >= 0.0) {
            return bad(format!(
                "entropy must be finite and >= 0, got {}",
                self.entropy
            ));
        }
        match &self.policy {
            PolicyKind::Seq2Seq { hidden, .. } | PolicyKind::Bilstm { hidden, .. }
                if *hidden == 0 =>
            {
                return bad(format!("{} hidden must be positive", self.policy.name()))
            }
            PolicyKind::Mlp { hidden } if hidden.contains(&0) => {
                return bad("MLP hidden widths must be positive".into())
            }
            _ => {}
        }
        if self.algo == Algo::SlRl && self.sl_iterations >= self.iterations {
            return bad(format!(
                "sl-rl needs sl_iterations ({}) below iterations ({})",
                self.sl_iterations, self.iterations
            ));
        }
        if !(0.0..1.0).contains(&self.average) {
            return bad(format!(
                "average must be a decay in [0, 1) (0: no averaging), got {}",
                self.average
            ));
        }
        if self.aggrevated_steps == 0 {
            return bad("aggrevated_steps must be at least 1".into());
        }
        if !(self.geometry_jitter.is_finite() && self.geometry_jitter >= 0.0) {
            return bad(format!(
                "geometry_jitter must be finite and >= 0, got {}",
                self.geometry_jitter
            ));
        }
        if !(0.0..=1.0).contains(&self.appearance_resample) {
            return bad(format!(
                "appearance_resample must be a probability in [0, 1], got {}",
                self.appearance_resample
            ));
        }
        if self.natural_steps == 0 {
            return bad("natural_steps must be at least 1".into());
        }
        if self.algo == Algo::Dagger && self.dagger_steps == 0 {
            return bad("dagger_steps must be at least 1".into());
        }
        self.recognizer
            .validate()
            .map_err(|e| Error::invalid(format!("config: {e}")))?;
        self.adam
            .build(1)
            .map_err(|e| Error::invalid(format!("config: adam: {e}")))?;
        self.rl_adam
            .build(1)
            .map_err(|e| Error::invalid(format!("config: rl_adam: {e}")))?;
        let natural = self
            .natural
            .build()
            .map_err(|e| Error::invalid(format!("config: natural: {e}")))?;
        Ok(CheckedConfig {
            config: self,
            natural,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_sections_keep_the_defaults_of_their_other_keys() {
        let c = TrainConfig::from_toml("[adam]\nlr = 0.01\n[natural]\nmax_kl = 0.05\n").unwrap();
        let d = TrainConfig::default();
        assert_eq!(c.adam.lr, 0.01);
        assert_eq!(c.adam.clip_norm, d.adam.clip_norm);
        assert_eq!(c.adam.beta2, d.adam.beta2);
        assert_eq!(c.natural.max_kl, 0.05);
        assert_eq!(c.natural.damping, d.natural.damping);
        assert_eq!(c.natural.solver, d.natural.solver);
        assert_eq!(c.rl_adam, d.rl_adam);
        // A full config reads as before, and the empty file is the default.
        assert_eq!(TrainConfig::from_toml("").unwrap(), d);
        let full = toml::to_string(&d).unwrap();
        assert_eq!(TrainConfig::from_toml(&full).unwrap(), d);
        // A tagged section is read whole: the solver's own keys follow its kind.
        let cg = "[natural.solver]\nkind = \"cg\"\niters = 7\n";
        assert_eq!(
            TrainConfig::from_toml(cg).unwrap().natural.solver,
            Solver::Cg { iters: 7 }
        );
    }

    #[test]
    fn errors_in_partial_sections_still_say_where() {
        let text = "iterations = 3\n[adam]\nlr = \"fast\"\n";
        let e = TrainConfig::from_toml(text).unwrap_err();
        assert_eq!(
            e.span().map(|s| text[..s.start].matches('\n').count() + 1),
            Some(3)
        );
        let text = "[natural]\nmax_kl = 0.05\nlambada = 1\n";
        let e = TrainConfig::from_toml(text).unwrap_err();
        assert!(e.message().contains("lambada"), "{}", e.message());
        assert!(e.span().is_some());
        // A misspelt key in a section is refused (sections read unknown keys silently before).
        let text = "[adam]\nlearning_rate = 0.1\n";
        let e = TrainConfig::from_toml(text).unwrap_err();
        assert!(e.message().contains("learning_rate"), "{}", e.message());
        assert_eq!(
            e.span().map(|s| text[..s.start].matches('\n').count() + 1),
            Some(2)
        );
        // Syntax errors come from the first reading.
        assert!(TrainConfig::from_toml("[adam\n")
            .unwrap_err()
            .span()
            .is_some());
    }
}
