//! A CROHME collection on disk: `inkml/<collection>/<name>.inkml` + `lg/<collection>_lg/<name>.lg`
//! (+ an optional `manifest.tsv` that names writers), joined into [`InkExpression`]s.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::convert::{convert, xmin_order, BBox};
use super::inkml::read_inkml;
use super::lg::{read_lg, Relation};
use super::{InkExpression, InkSymbol};
use crate::{Error, Result};

/// Reads one expression from its InkML file (the ink) and label graph (symbols and layout).
/// `writer` overrides the InkML `writer` annotation when given.
pub fn read_expression(
    inkml: &Path,
    lg: &Path,
    id: &str,
    writer: Option<&str>,
) -> Result<InkExpression> {
    let ink = read_inkml(inkml)?;
    let graph = read_lg(lg)?;
    let layout = graph.layout_tree()?;
    let mut symbols = Vec::with_capacity(graph.objects.len());
    for o in &graph.objects {
        let mut strokes = Vec::new();
        let mut first = usize::MAX;
        for t in &o.trace_ids {
            let trace = ink.trace(t).ok_or_else(|| {
                Error::parse(
                    &graph.file,
                    o.line,
                    format!(
                        "symbol {} uses trace {t}, which {} does not have",
                        o.id,
                        inkml.display()
                    ),
                )
            })?;
            if trace.points.is_empty() {
                return Err(Error::parse(
                    &graph.file,
                    o.line,
                    format!(
                        "symbol {} uses trace {t}, which has no points in {}",
                        o.id,
                        inkml.display()
                    ),
                ));
            }
            first = first.min(ink.trace_order(t).unwrap());
            strokes.push(trace.points.clone());
        }
        let bbox = BBox::of_points(strokes.iter().flatten()).expect("non-empty strokes");
        symbols.push(InkSymbol {
            class: o.class.clone(),
            source_id: o.id.clone(),
            trace_ids: o.trace_ids.clone(),
            first_stroke: first,
            strokes,
            bbox,
        });
    }
    let x_min: Vec<f64> = symbols.iter().map(|s| s.bbox.x_min).collect();
    let first: Vec<usize> = symbols.iter().map(|s| s.first_stroke).collect();
    let order = xmin_order(&x_min, &first);
    let classes: Vec<String> = symbols.iter().map(|s| s.class.clone()).collect();
    let conv = convert(&classes, &layout, &order);
    let mut relations: Vec<Relation> = layout.parent.iter().flatten().map(|&(_, r)| r).collect();
    relations.sort();
    relations.dedup();
    let mut by_obj: Vec<Option<InkSymbol>> = symbols.into_iter().map(Some).collect();
    let symbols = order.iter().map(|&i| by_obj[i].take().unwrap()).collect();
    let writer = writer
        .map(str::to_string)
        .or(ink.writer.clone())
        .unwrap_or_else(|| writer_proxy(id));
    Ok(InkExpression {
        id: id.to_string(),
        writer,
        latex: ink.latex.clone().unwrap_or_default(),
        symbols,
        tree: conv.tree,
        layout_heads: conv.layout_heads,
        layout_labels: conv.layout_labels,
        relations,
    })
}

/// Writer for files without one: MathBrush names start with a session id (`200926-1550-0`).
fn writer_proxy(id: &str) -> String {
    let name = id.rsplit('/').next().unwrap_or(id);
    match name.rsplit_once('-') {
        Some((session, _)) => format!("session:{session}"),
        None => name.to_string(),
    }
}

/// What an import read and what it skipped, with the reason for each.
#[derive(Debug, Default)]
pub struct CrohmeImport {
    pub expressions: Vec<InkExpression>,
    pub skipped: Vec<(PathBuf, Error)>,
    /// Problems that lost nothing but a detail (a bad manifest line: that writer then comes
    /// from the InkML file).
    pub warnings: Vec<Error>,
}

/// Reads `manifest.tsv` (subset, name, writer, ...) into id -> writer, if present; bad lines
/// become warnings.
fn read_manifest_writers(dir: &Path, warnings: &mut Vec<Error>) -> HashMap<String, String> {
    let path = dir.join("manifest.tsv");
    let mut map = HashMap::new();
    if !path.exists() {
        return map;
    }
    let text = match std::fs::read(&path) {
        Ok(b) => super::inkml::decode_text(&b),
        Err(e) => {
            warnings.push(Error::io(&path, e));
            return map;
        }
    };
    for (k, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split('\t').collect();
        if line.trim().is_empty() {
            continue;
        }
        if f.len() < 3 || f[2].trim().is_empty() {
            warnings.push(Error::parse(
                path.display(),
                k + 1,
                "expected subset, name, writer; line ignored",
            ));
            continue;
        }
        map.insert(format!("{}/{}", f[0], f[1]), f[2].to_string());
    }
    map
}

/// Every `(id, inkml, lg)` of a CROHME directory, sorted by id.
pub fn list_files(dir: &Path) -> Result<Vec<(String, PathBuf, PathBuf)>> {
    let inkml_dir = dir.join("inkml");
    let rd = std::fs::read_dir(&inkml_dir).map_err(|e| Error::io(&inkml_dir, e))?;
    let mut out = Vec::new();
    for coll in rd {
        let coll = coll.map_err(|e| Error::io(&inkml_dir, e))?.path();
        if !coll.is_dir() {
            continue;
        }
        let cname = coll.file_name().unwrap().to_string_lossy().to_string();
        for f in std::fs::read_dir(&coll).map_err(|e| Error::io(&coll, e))? {
            let f = f.map_err(|e| Error::io(&coll, e))?.path();
            if f.extension().and_then(|e| e.to_str()) != Some("inkml") {
                continue;
            }
            let name = f.file_stem().unwrap().to_string_lossy().to_string();
            let lg = dir
                .join("lg")
                .join(format!("{cname}_lg"))
                .join(format!("{name}.lg"));
            out.push((format!("{cname}/{name}"), f, lg));
        }
    }
    out.sort();
    Ok(out)
}

/// Reads every expression of a CROHME directory. A file that cannot be read is recorded in
/// `skipped` with its reason; the import goes on.
pub fn read_crohme(dir: &Path, progress: bool) -> Result<CrohmeImport> {
    let mut imp = CrohmeImport::default();
    let writers = read_manifest_writers(dir, &mut imp.warnings);
    let files = list_files(dir)?;
    let bar = super::progress_bar(files.len() as u64, "reading CROHME", progress);
    for (id, inkml, lg) in files {
        match read_expression(&inkml, &lg, &id, writers.get(&id).map(String::as_str)) {
            Ok(e) => imp.expressions.push(e),
            Err(e) => imp.skipped.push((inkml, e)),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(imp)
}
