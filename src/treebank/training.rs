//! A treebank parser trained end to end: the lexicon of the training file, the three tasks
//! (training episodes with word dropout), the learner, and the model scored on the files as
//! `eval` scores them.

use super::config::CheckedTreebankConfig;
use super::files::Treebank;
use super::lexicon::Lexicon;
use super::model::{TreebankModel, TreebankTraining};
use super::sentences::{feature_set, instances, system, with_known_relations};
use crate::error::{Error, Result};
use crate::imitation::policy::PolicyKind;
use crate::imitation::train::{
    train, with_threads, IterationRecord, Splits, TrainOptions, TrainOutcome,
};
use crate::imitation::Algo;
use crate::nn::Architecture;
use crate::parsing::conllu::Sentence;
use crate::parsing::eval::{evaluate, Punct, Relations, Scores, SplitScores};
use crate::parsing::{ParsingTask, WordDropout};

/// Sentences decoded in one lockstep batch when the run scores its files.
const PARSE_BATCH: usize = 64;

/// A finished run: the learner's outcome, the model, and its scores on the three files.
pub struct TreebankRun {
    pub outcome: TrainOutcome,
    pub model: TreebankModel,
    pub train: Scores,
    pub validation: Scores,
    pub test: Scores,
}

/// Trains a parser on `tb`'s training file, selecting on its dev file, within the config's
/// threads; `on_record` sees every iteration's record as it is logged.
pub fn train_treebank(
    tb: &Treebank,
    cfg: &CheckedTreebankConfig,
    options: &TrainOptions,
    on_record: impl FnMut(&IterationRecord) + Send,
) -> Result<TreebankRun> {
    with_threads(cfg.train.threads, move || {
        let c = cfg.train.get();
        if !matches!(c.policy, PolicyKind::Bilstm { .. }) {
            return Err(Error::invalid(format!(
                "a treebank parser reads its words through the encoder's embeddings at the \
                 items' positions: it needs the bilstm policy, not {}",
                c.policy.name()
            )));
        }
        let lex = Lexicon::build(&tb.train, &cfg.words)?;
        let name = |p: &std::path::Path| p.display().to_string();
        let train_inst = instances(&tb.train, &lex, &name(&tb.files.train))?;
        let system = system(&train_inst);
        let mut set = cfg.parsing.feature_set(feature_set());
        if c.algo() == Algo::Random {
            // As for algebra: the random baseline reads no observation.
            set.labels = false;
        }
        let known = |s: &[Sentence], p: &std::path::Path| {
            with_known_relations(&system, instances(s, &lex, &name(p))?)
        };
        let dev = ParsingTask::new(system.clone(), known(&tb.dev, &tb.files.dev)?, set)?;
        let test = ParsingTask::new(system.clone(), known(&tb.test, &tb.files.test)?, set)?;
        let scored = ParsingTask::new(system.clone(), train_inst, set)?;
        let mut arch = c.policy.architecture(&scored)?;
        let Architecture::Seq2Seq(sc) = &mut arch else {
            return Err(Error::invalid(
                "the bilstm policy's architecture is a seq2seq's",
            ));
        };
        sc.embedding = Some(lex.embedding(&cfg.words));
        let policy = c
            .algo
            .trained_architecture(arch, c.iterations)
            .build::<f32>()?;
        crate::imitation::memory::check_training_memory(c, policy.num_params())?;
        let init = policy.init_params(c.seed);
        let perturbed = match cfg.words.dropout_alpha {
            a if a > 0.0 => Some(
                scored
                    .clone()
                    .with_word_dropout(WordDropout::new(a as f32, lex.word_counts())?),
            ),
            _ => None,
        };
        let outcome = train(
            &cfg.train,
            policy.as_ref(),
            init,
            Splits {
                train: perturbed.as_ref().unwrap_or(&scored),
                train_scored: &scored,
                validation: &dev,
                test: &test,
            },
            options,
            on_record,
        )?;
        let training = TreebankTraining {
            treebank: tb.files.name.clone(),
            features: set,
            lexicon: lex,
            relations: system.labels().to_vec(),
            root_relation: system.label_name(system.root_label()).to_string(),
            config: cfg.unchecked().to_json()?,
            best_iteration: outcome.best_iteration,
            uas: SplitScores::default(),
            las: SplitScores::default(),
        };
        let model = TreebankModel::new(policy.as_ref(), outcome.best_params.clone(), training)?;
        let score = |gold: &[Sentence], p: &std::path::Path| -> Result<Scores> {
            let pred = model.parse(gold, &name(p), PARSE_BATCH)?;
            evaluate(
                gold,
                &pred,
                Punct::Include,
                Relations::Universal,
                &name(p),
                "the parse",
            )
        };
        let (tr, va, te) = (
            score(&tb.train, &tb.files.train)?,
            score(&tb.dev, &tb.files.dev)?,
            score(&tb.test, &tb.files.test)?,
        );
        let split = |f: fn(&Scores) -> f64| SplitScores {
            train: f(&tr),
            validation: f(&va),
            test: f(&te),
        };
        let model = model.with_scores(split(|s| s.uas), split(|s| s.las))?;
        Ok(TreebankRun {
            outcome,
            model,
            train: tr,
            validation: va,
            test: te,
        })
    })
}
