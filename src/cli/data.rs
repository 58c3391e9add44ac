//! `aggrevated data ...`: import CROHME, generate synthetic handwriting, inspect and export.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, Subcommand};

use crate::algebra::crohme::read_crohme;
use crate::algebra::dataset::{self, from_crohme, Benchmark, Dataset, Split, SplitScheme};
use crate::algebra::features::{Featurizer, HogConfig};
use crate::algebra::recognize::RecognizerConfig;
use crate::algebra::render::RenderOptions;
use crate::algebra::show::expression_picture;
use crate::algebra::synth::{synthetic_dataset, SynthOptions};
use crate::{Error, Result};

#[derive(Args, Debug)]
pub struct DataArgs {
    #[command(subcommand)]
    pub command: DataCommand,
}

#[derive(Subcommand, Debug)]
pub enum DataCommand {
    /// Read a CROHME directory (inkml/, lg/, manifest.tsv) into a prepared benchmark.
    ImportCrohme {
        /// The CROHME directory, e.g. ../shared/data/crohme.
        dir: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// crohme-all, crohme-equations (projective, '=', Right/Sup/Sub only) or crohme-projective.
        #[arg(long, default_value = "crohme-all")]
        benchmark: String,
        /// Seed of the writer-disjoint 80/10/10 split.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Side of the symbol images (HoG uses 8-pixel cells: a multiple of 8).
        #[arg(long, default_value_t = 32)]
        image_size: u32,
        /// writer: writer-disjoint over all expressions; collection-writer: writer-disjoint
        /// within each collection, so every split holds each collection's share.
        #[arg(long, default_value = "writer")]
        split_by: String,
    },
    /// Generate synthetic handwritten equations (the committed set: --equations 400 --seed 2017).
    Synth {
        #[arg(long, default_value_t = 400)]
        equations: usize,
        #[arg(long, default_value_t = 2017)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        /// Side of the symbol images (a multiple of 8).
        #[arg(long, default_value_t = 32)]
        image_size: u32,
    },
    /// Counts, split sizes, symbols per expression, a nearest-centroid recognition baseline.
    Stats {
        /// A prepared dataset directory, or `synthetic` for the embedded one.
        dataset: String,
        #[arg(long)]
        json: bool,
        /// Also train the parser's symbol recognizer (default settings) on the training split
        /// and report its accuracy on validation and test.
        #[arg(long)]
        recognizer: bool,
        /// With --recognizer: read the online pen features beside HoG and box shape (the
        /// recognizer's `ink = true`).
        #[arg(long, requires = "recognizer")]
        ink: bool,
        /// With --recognizer: also train on this prepared dataset's symbols by training writers
        /// and by writers the dataset does not hold (the recognizer's `extra_data`).
        #[arg(long, requires = "recognizer")]
        extra_data: Option<String>,
        /// With --recognizer: the recognizer's settings from a train config's `[recognizer]`
        /// (--ink and --extra-data add to them).
        #[arg(long, requires = "recognizer")]
        config: Option<PathBuf>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Write the symbol trees as CoNLL-U.
    Export {
        dataset: String,
        #[arg(long)]
        out: PathBuf,
    },
    /// Draw one expression's symbols with its gold arcs and labels.
    Show {
        dataset: String,
        /// Expression id, e.g. synthetic/eq0001 or HAMEX/formulaire015-equation001.
        id: String,
        #[arg(long)]
        out: PathBuf,
    },
}

/// Writes into a fresh sibling directory, then swaps it in, so a failed run loses nothing.
fn save_atomically(ds: &Dataset, out: &Path) -> Result<()> {
    if out.exists() {
        let is_dataset = out.join("dataset.json").exists();
        let empty = std::fs::read_dir(out)
            .map_err(|e| Error::io(out, e))?
            .next()
            .is_none();
        if !is_dataset && !empty {
            return Err(Error::invalid(format!(
                "{} exists and is not a prepared dataset; refusing to replace it",
                out.display()
            )));
        }
    }
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = out.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    }
    ds.save(&tmp)?;
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(|e| Error::io(out, e))?;
    }
    std::fs::rename(&tmp, out).map_err(|e| Error::io(out, e))
}

fn featurizer(size: u32) -> Result<Featurizer> {
    Featurizer::new(
        RenderOptions {
            size,
            ..Default::default()
        },
        HogConfig::default(),
    )
}

fn print_splits(ds: &Dataset) -> Result<()> {
    let s = ds.split_sizes();
    outln!(
        "{}: {} expressions, {} symbols; splits train {} / validation {} / test {}",
        ds.meta.name,
        ds.meta.expressions,
        ds.meta.symbols,
        s.train,
        s.validation,
        s.test
    );
    Ok(())
}

pub fn run(args: DataArgs) -> Result<()> {
    match args.command {
        DataCommand::ImportCrohme {
            dir,
            out,
            benchmark,
            seed,
            image_size,
            split_by,
        } => {
            let b = Benchmark::from_name(&benchmark)?;
            let scheme = SplitScheme::from_name(&split_by)?;
            let fz = featurizer(image_size)?;
            let t = Instant::now();
            let imp = read_crohme(&dir, true)?;
            for w in &imp.warnings {
                eprintln!("warning: {w}");
            }
            for (f, e) in &imp.skipped {
                eprintln!("skipped {}: {e}", f.display());
            }
            outln!(
                "read {} expressions, skipped {} ({:.2?})",
                imp.expressions.len(),
                imp.skipped.len(),
                t.elapsed()
            );
            let ds = from_crohme(
                &imp,
                b,
                &dir.display().to_string(),
                (seed, scheme),
                &fz,
                true,
            )?;
            save_atomically(&ds, &out)?;
            print_splits(&ds)?;
            outln!("wrote {} ({:.2?} in all)", out.display(), t.elapsed());
        }
        DataCommand::Synth {
            equations,
            seed,
            out,
            image_size,
        } => {
            let t = Instant::now();
            let opts = SynthOptions {
                equations,
                seed,
                ..Default::default()
            };
            let ds = synthetic_dataset(&opts, &featurizer(image_size)?, true)?;
            save_atomically(&ds, &out)?;
            print_splits(&ds)?;
            outln!(
                "wrote {} ({:.2?}); sha256 {}",
                out.display(),
                t.elapsed(),
                dataset::digest(&out)?
            );
        }
        DataCommand::Stats {
            dataset: name,
            json,
            recognizer,
            ink,
            extra_data,
            config,
            seed,
        } => {
            let ds = Dataset::open(&name)?;
            let mut s = dataset::stats(&ds);
            if recognizer {
                let (mut cfg, source): (RecognizerConfig, _) = match &config {
                    Some(p) => {
                        let mut file = crate::imitation::ConfigFile::read(p)?;
                        (file.take_section("recognizer")?, file.source().clone())
                    }
                    None => Default::default(),
                };
                cfg.ink |= ink;
                if extra_data.is_some() {
                    cfg.extra_data = extra_data;
                }
                // Checked here, where the file's lines are known (the fit checks it again).
                cfg.checked().map_err(|e| source.place(e))?;
                s.recognizer = Some(recognizer_accuracy(&ds, &cfg, seed)?);
            }
            if json {
                outln!(
                    "{}",
                    serde_json::to_string_pretty(&s).map_err(|e| Error::invalid(e.to_string()))?
                );
            } else {
                outln!("dataset        {}", s.name);
                outln!("expressions    {}", s.expressions);
                outln!("symbols        {}", s.symbols);
                outln!("classes        {}", s.classes);
                outln!("projective     {}", s.projective);
                outln!(
                    "splits         train {} / validation {} / test {}",
                    s.splits.train,
                    s.splits.validation,
                    s.splits.test
                );
                let z = s.symbols_per_expression;
                outln!(
                    "symbols/expr   min {} median {} mean {:.1} max {}",
                    z.min,
                    z.median,
                    z.mean,
                    z.max
                );
                outln!("features       {} (HoG + geometry)", s.feature_dim);
                let labels: Vec<String> =
                    s.labels.iter().map(|(l, n)| format!("{l} {n}")).collect();
                outln!("arcs           {}", labels.join(", "));
                outln!(
                    "nearest-centroid symbol accuracy (HoG, test) {:.3}",
                    s.nearest_centroid_test_accuracy
                );
                if let Some(r) = &s.recognizer {
                    outln!(
                        "recognizer symbol accuracy     validation {:.3} / test {:.3} ({:.1} s)",
                        r.validation,
                        r.test,
                        r.seconds
                    );
                    if let Some((v, t)) = r.first_stage {
                        outln!("  its first stage alone          validation {v:.3} / test {t:.3}");
                    }
                    let top: Vec<String> = r
                        .confusions
                        .iter()
                        .map(|(t, p, n)| format!("{t}->{p} {n}"))
                        .collect();
                    outln!(
                        "  most frequent confusions (validation): {}",
                        top.join(", ")
                    );
                }
            }
        }
        DataCommand::Export { dataset: name, out } => {
            let ds = Dataset::open(&name)?;
            std::fs::write(&out, dataset::to_conllu(&ds)).map_err(|e| Error::io(&out, e))?;
            outln!(
                "wrote {} expressions to {}",
                ds.expressions.len(),
                out.display()
            );
        }
        DataCommand::Show {
            dataset: name,
            id,
            out,
        } => {
            let ds = Dataset::open(&name)?;
            let i = ds
                .find(&id)
                .ok_or_else(|| Error::invalid(format!("no expression {id:?} in {name}")))?;
            let e = &ds.expressions[i];
            let classes: Vec<String> = e.symbols.iter().map(|s| s.class.clone()).collect();
            let title = format!("{}  [{}]  {}", e.id, e.split.as_str(), e.latex);
            let pic = expression_picture(&title, &ds.images(i)?, &classes, &e.tree);
            pic.save(&out)
                .map_err(|err| Error::invalid(format!("{}: {err}", out.display())))?;
            outln!("wrote {}", out.display());
        }
    }
    Ok(())
}

fn recognizer_accuracy(
    ds: &Dataset,
    cfg: &RecognizerConfig,
    seed: u64,
) -> Result<dataset::RecognizerStats> {
    use crate::algebra::experiment::Recognition;
    use crate::algebra::recognize::most_probable;
    use crate::algebra::recognize::{
        columns_for, expression_rows, fraction_right, split_rows, ExtraData, SymbolClassifier,
    };
    let t0 = std::time::Instant::now();
    let cols = columns_for(ds, cfg)?;
    let clf = if cfg.neighbours {
        // The second stage is fitted on out-of-fold posteriors: the folds' fits come too.
        Recognition::fit(ds, cfg, seed)?.classifier
    } else {
        let (mut x, mut y) = split_rows(ds, Split::Train, cols)?;
        if let Some(extra) = ExtraData::open(ds, cfg)? {
            let writers = ds.split(Split::Train).map(|e| e.writer.as_str()).collect();
            (x, y) = extra.extend(x, y, &writers, cols)?;
        }
        SymbolClassifier::fit(x.view(), &y, ds.meta.classes.clone(), cols, cfg, seed)?
    };
    // Whole expressions, so that a second stage sees each symbol's neighbours; the first
    // stage runs once per split, and its own predictions come from the same posteriors.
    let predict = |split: Split| -> Result<(Vec<usize>, Vec<usize>, Vec<usize>)> {
        let es: Vec<_> = ds.split(split).collect();
        let (x, y) = expression_rows(ds, es.iter().copied(), |_| true, cols)?;
        let lengths: Vec<usize> = es.iter().map(|e| e.symbols.len()).collect();
        let first = clf.row_posteriors(x.view())?;
        let predicted = clf
            .finish_each(first.view(), &lengths)?
            .iter()
            .flat_map(|p| most_probable(p.view()))
            .collect();
        Ok((predicted, most_probable(first.view()), y))
    };
    let (predicted, first_validation, y) = predict(Split::Validation)?;
    let (test_predicted, first_test, test_y) = predict(Split::Test)?;
    // Tempering keeps each row's order, so the first stage's classes are its own.
    let first_stage = clf.reads_neighbours().then(|| {
        (
            fraction_right(&first_validation, &y),
            fraction_right(&first_test, &test_y),
        )
    });
    let validation = fraction_right(&predicted, &y);
    let mut confusions: std::collections::BTreeMap<(usize, usize), usize> = Default::default();
    for (p, t) in predicted.into_iter().zip(y) {
        if p != t {
            *confusions.entry((t, p)).or_default() += 1;
        }
    }
    let mut confusions: Vec<_> = confusions.into_iter().collect();
    confusions.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let c = &ds.meta.classes;
    Ok(dataset::RecognizerStats {
        validation,
        test: fraction_right(&test_predicted, &test_y),
        seconds: t0.elapsed().as_secs_f64(),
        first_stage,
        confusions: confusions
            .into_iter()
            .take(10)
            .map(|((t, p), n)| (c[t].clone(), c[p].clone(), n))
            .collect(),
    })
}
