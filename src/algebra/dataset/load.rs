//! Reading the on-disk format: [`Dataset::open`] and [`Dataset::load`], which check every file
//! against `dataset.json` and report the file and line of what does not fit.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use super::format::{
    csv_err, dequantize, header, meta_checksum, write_err, CHECKED_FILES, FEATURE_MAGIC, INK_MAGIC,
};
use super::{resolve, Dataset, DatasetMeta, Expression, Split, Symbol, FORMAT_VERSION};
use crate::algebra::features::GEOMETRY_DIM;
use crate::algebra::ink;
use crate::checksum::sha256_hex;
use crate::parsing::tree::DepTree;
use crate::{Error, Result};

/// The `sha256` map of `dataset.json`; `None` in a dataset prepared before checksums, which
/// loads unchecked.
#[derive(serde::Deserialize)]
struct Checksums {
    #[serde(default)]
    sha256: Option<BTreeMap<String, String>>,
}

impl Checksums {
    /// The bytes of `dir/name`, checked against the map when there is one.
    fn read(&self, dir: &Path, name: &str) -> Result<Vec<u8>> {
        let path = dir.join(name);
        let bytes = std::fs::read(&path).map_err(write_err(&path))?;
        if let Some(sums) = &self.sha256 {
            let expected = sums.get(name).ok_or_else(|| {
                Error::invalid(format!(
                    "{}: no checksum for {name} in its sha256 map",
                    dir.join("dataset.json").display()
                ))
            })?;
            crate::checksum::verify(&path, None, expected, &sha256_hex(&[&bytes]))?;
        }
        Ok(bytes)
    }
}

/// The online feature rows of `ink.bin`, dequantised (none when `meta.ink_dim` is 0).
fn read_ink(dir: &Path, meta: &DatasetMeta, sums: &Checksums) -> Result<Vec<f32>> {
    if meta.ink_dim == 0 {
        return Ok(Vec::new());
    }
    let path = dir.join("ink.bin");
    let bytes = sums.read(dir, "ink.bin")?;
    let Some([rows, cols]) = header::<2>(&bytes, INK_MAGIC) else {
        return Err(Error::parse(
            path.display(),
            0,
            "not an online feature matrix (bad magic)",
        ));
    };
    if rows != meta.symbols
        || cols != meta.ink_dim
        || Some(bytes.len()) != rows.checked_mul(cols).map(|b| b + 24)
    {
        return Err(Error::parse(
            path.display(),
            0,
            format!(
                "{rows} rows of {cols} values in {} bytes; dataset.json says {} rows of {}",
                bytes.len(),
                meta.symbols,
                meta.ink_dim
            ),
        ));
    }
    Ok(bytes[24..].iter().map(|&q| ink::dequantize(q)).collect())
}

impl Dataset {
    /// Loads the dataset named by [`resolve`].
    pub fn open(name_or_dir: &str) -> Result<Dataset> {
        Dataset::load(&resolve(name_or_dir))
    }

    /// Loads a dataset saved by [`Dataset::save`]. Images stay on disk until [`Dataset::images`].
    pub fn load(dir: &Path) -> Result<Dataset> {
        let meta_path = dir.join("dataset.json");
        let text = std::fs::read_to_string(&meta_path).map_err(write_err(&meta_path))?;
        let meta: DatasetMeta = serde_json::from_str(&text)
            .map_err(|e| Error::parse(meta_path.display(), e.line(), e.to_string()))?;
        if meta.format_version != FORMAT_VERSION {
            return Err(Error::parse(
                meta_path.display(),
                1,
                format!(
                    "format version {}, this build reads {FORMAT_VERSION}",
                    meta.format_version
                ),
            ));
        }
        // After the version: a newer format is named as such, not as a checksum mismatch.
        let sums: Checksums = serde_json::from_str(&text)
            .map_err(|e| Error::parse(meta_path.display(), e.line(), e.to_string()))?;
        if let Some(map) = &sums.sha256 {
            let expected = map.get("dataset.json").map_or("none", String::as_str);
            let got = meta_checksum(&meta);
            crate::checksum::verify(&meta_path, Some("metadata"), expected, &got)?;
            if let Some(k) = map
                .keys()
                .find(|k| k.as_str() != "dataset.json" && !CHECKED_FILES.contains(&k.as_str()))
            {
                return Err(Error::invalid(format!(
                    "{}: sha256 names {k:?}, not a file of a prepared dataset",
                    meta_path.display()
                )));
            }
        }
        let class_index: HashMap<&str, usize> = meta
            .classes
            .iter()
            .enumerate()
            .map(|(i, c)| (c.as_str(), i))
            .collect();

        // The four files are read and checksummed side by side (most of the loading time of a
        // large dataset); their errors still come in this order.
        let ((ex_bytes, f_bytes), (sym_bytes, ink_values)) = rayon::join(
            || {
                rayon::join(
                    || sums.read(dir, "expressions.csv"),
                    || sums.read(dir, "features.bin"),
                )
            },
            || {
                rayon::join(
                    || sums.read(dir, "symbols.csv"),
                    || read_ink(dir, &meta, &sums),
                )
            },
        );

        // Expressions.
        let ex_path = dir.join("expressions.csv");
        let ex_bytes = ex_bytes?;
        let mut r = csv::Reader::from_reader(ex_bytes.as_slice());
        let mut heads_of: Vec<(Vec<usize>, Vec<String>, usize)> = Vec::new();
        let mut expressions: Vec<Expression> = Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        for rec in r.records() {
            let rec = rec.map_err(|e| csv_err(&ex_path, e))?;
            let line = rec.position().map_or(0, |p| p.line() as usize);
            if rec.len() != 6 {
                return Err(Error::parse(
                    ex_path.display(),
                    line,
                    format!("{} fields, expected 6", rec.len()),
                ));
            }
            let split = Split::from_name(&rec[2]).ok_or_else(|| {
                Error::parse(
                    ex_path.display(),
                    line,
                    format!("unknown split {:?}", &rec[2]),
                )
            })?;
            index.insert(rec[0].to_string(), expressions.len());
            expressions.push(Expression {
                id: rec[0].to_string(),
                writer: rec[1].to_string(),
                split,
                latex: rec[5].to_string(),
                symbols: Vec::new(),
                tree: DepTree::new(vec![0], None).expect("placeholder tree of one token"),
            });
            heads_of.push((Vec::new(), Vec::new(), 0));
        }

        // Features.
        let f_path = dir.join("features.bin");
        let bytes = f_bytes?;
        let Some([rows, hd, gd]) = header::<3>(&bytes, FEATURE_MAGIC) else {
            return Err(Error::parse(
                f_path.display(),
                0,
                "not a feature matrix (bad magic)",
            ));
        };
        let row_bytes = hd.saturating_add(gd.saturating_mul(4));
        if rows != meta.symbols
            || hd != meta.hog_dim
            || hd + gd != meta.feature_dim
            || Some(bytes.len()) != rows.checked_mul(row_bytes).map(|b| b + 32)
        {
            return Err(Error::parse(
                f_path.display(),
                0,
                format!(
                    "{rows} rows of {hd} HoG + {gd} geometry values in {} bytes; dataset.json says {} rows of {} + {}",
                    bytes.len(),
                    meta.symbols,
                    meta.hog_dim,
                    meta.feature_dim - meta.hog_dim
                ),
            ));
        }
        let cols = hd + gd;
        let mut values: Vec<f32> = Vec::with_capacity(rows * cols);
        for row in bytes[32..].chunks_exact(row_bytes) {
            values.extend(row[..hd].iter().map(|&q| dequantize(q)));
            values.extend(
                row[hd..]
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            );
        }
        // HoG bytes are always finite; geometry floats need not be (a bit flip in a legacy
        // file, or a NaN written there).
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            let (symbol, col) = (i / cols, i % cols);
            return Err(Error::invalid(format!(
                "{}: symbol {symbol} (line {} of symbols.csv): feature {col} ({}) is {}",
                f_path.display(),
                symbol + 2,
                meta.feature_names.get(col).map_or("?", String::as_str),
                values[i]
            )));
        }

        let ink_values = ink_values?;
        let ink_dim = meta.ink_dim;

        // Symbols.
        let sym_path = dir.join("symbols.csv");
        let sym_bytes = sym_bytes?;
        let mut r = csv::Reader::from_reader(sym_bytes.as_slice());
        let mut row = 0usize;
        let perr = |line: usize, m: String| Error::parse(sym_path.display(), line, m);
        for rec in r.records() {
            let rec = rec.map_err(|e| csv_err(&sym_path, e))?;
            let line = rec.position().map_or(0, |p| p.line() as usize);
            if rec.len() != 8 + GEOMETRY_DIM {
                return Err(perr(
                    line,
                    format!("{} fields, expected {}", rec.len(), 8 + GEOMETRY_DIM),
                ));
            }
            let &ei = index.get(&rec[0]).ok_or_else(|| {
                perr(
                    line,
                    format!("expression {:?} is not in expressions.csv", &rec[0]),
                )
            })?;
            let e = &mut expressions[ei];
            let num = |k: usize| -> Result<usize> {
                rec[k].parse().map_err(|_| {
                    perr(
                        line,
                        format!("column {}: {:?} is not a number", k + 1, &rec[k]),
                    )
                })
            };
            if num(1)? != e.symbols.len() + 1 {
                return Err(perr(line, format!("position {} out of order", &rec[1])));
            }
            let class_id = *class_index
                .get(&rec[2])
                .ok_or_else(|| perr(line, format!("class {:?} not in dataset.json", &rec[2])))?;
            if row >= rows {
                return Err(perr(line, "more symbols than feature rows".into()));
            }
            let mut geometry = [0f32; GEOMETRY_DIM];
            for (k, g) in geometry.iter_mut().enumerate() {
                *g = rec[7 + k]
                    .parse()
                    .ok()
                    .filter(|g: &f32| g.is_finite())
                    .ok_or_else(|| {
                        perr(
                            line,
                            format!("geometry {:?} is not a finite number", &rec[7 + k]),
                        )
                    })?;
            }
            if heads_of[ei].2 == 0 {
                heads_of[ei].2 = line;
            }
            heads_of[ei].0.push(num(3)?);
            heads_of[ei].1.push(rec[4].to_string());
            e.symbols.push(Symbol {
                class: rec[2].to_string(),
                class_id,
                source_id: rec[7 + GEOMETRY_DIM].to_string(),
                geometry,
                features: values[row * cols..(row + 1) * cols].to_vec(),
                ink: ink_values[row * ink_dim..(row + 1) * ink_dim].to_vec(),
            });
            row += 1;
        }
        if row != rows {
            return Err(perr(
                0,
                format!("{row} symbols, feature matrix has {rows} rows"),
            ));
        }
        for (e, (heads, labels, line)) in expressions.iter_mut().zip(heads_of) {
            if heads.is_empty() {
                return Err(Error::parse(
                    ex_path.display(),
                    0,
                    format!("expression {} has no symbols in symbols.csv", e.id),
                ));
            }
            e.tree = DepTree::new(heads, Some(labels)).map_err(|t| {
                Error::parse(
                    sym_path.display(),
                    line,
                    format!("expression {}: {t}", e.id),
                )
            })?;
        }
        Ok(Dataset {
            meta,
            expressions,
            images: None,
            dir: Some(dir.to_path_buf()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algebra::features::Featurizer;
    use crate::algebra::ink::INK_DIM;

    fn small(dir: &Path) -> Dataset {
        let opts = crate::algebra::synth::SynthOptions {
            equations: 6,
            seed: 4,
            per_writer: 2,
            ..Default::default()
        };
        let ds =
            crate::algebra::synth::synthetic_dataset(&opts, &Featurizer::default(), false).unwrap();
        ds.save(dir).unwrap();
        ds
    }

    #[test]
    fn corrupt_files_give_clear_errors() {
        let dir = std::env::temp_dir().join(format!("aggrevated-corrupt-{}", std::process::id()));
        let ds = small(&dir);
        let back = Dataset::load(&dir).unwrap();
        assert_eq!(back.expressions, ds.expressions);
        assert_eq!(back.images(1).unwrap(), ds.images(1).unwrap());
        // The checks below are those behind the checksums (which would name any edit first,
        // tests/dataset_checksums.rs): of a dataset prepared before them, without its map.
        let meta_path = dir.join("dataset.json");
        let mut meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&meta_path).unwrap()).unwrap();
        assert!(meta.as_object_mut().unwrap().remove("sha256").is_some());
        std::fs::write(&meta_path, serde_json::to_string_pretty(&meta).unwrap()).unwrap();
        let sym = std::fs::read_to_string(dir.join("symbols.csv")).unwrap();
        let feats = std::fs::read(dir.join("features.bin")).unwrap();

        // A head that makes a cycle: symbols.csv line of the expression.
        let mut lines: Vec<String> = sym.lines().map(str::to_string).collect();
        let f: Vec<&str> = lines[1].split(',').collect();
        let mut g: Vec<String> = f.iter().map(|s| s.to_string()).collect();
        g[3] = "1".into();
        lines[1] = g.join(",");
        std::fs::write(dir.join("symbols.csv"), lines.join("\n") + "\n").unwrap();
        let e = Dataset::load(&dir).unwrap_err().to_string();
        assert!(
            e.contains("symbols.csv:2:") && e.contains("synthetic/eq0001"),
            "{e}"
        );

        // A non-numeric head.
        std::fs::write(
            dir.join("symbols.csv"),
            sym.replacen(",0,ROOT,", ",x,ROOT,", 1),
        )
        .unwrap();
        let e = Dataset::load(&dir).unwrap_err().to_string();
        assert!(
            e.contains("symbols.csv:") && e.contains("\"x\" is not a number"),
            "{e}"
        );
        std::fs::write(dir.join("symbols.csv"), &sym).unwrap();

        // Truncated and mislabelled feature matrices.
        std::fs::write(dir.join("features.bin"), &feats[..feats.len() - 3]).unwrap();
        let e = Dataset::load(&dir).unwrap_err().to_string();
        assert!(e.contains("features.bin") && e.contains("bytes"), "{e}");
        std::fs::write(dir.join("features.bin"), b"PNG....").unwrap();
        assert!(Dataset::load(&dir)
            .unwrap_err()
            .to_string()
            .contains("bad magic"));
        std::fs::write(dir.join("features.bin"), &feats).unwrap();

        // Online features: stored at their computed precision, a truncated file is an error.
        assert_eq!(back.meta.ink_dim, INK_DIM);
        assert!(back.expressions[0]
            .symbols
            .iter()
            .all(|s| s.ink.len() == INK_DIM));
        let ink = std::fs::read(dir.join("ink.bin")).unwrap();
        std::fs::write(dir.join("ink.bin"), &ink[..ink.len() - 1]).unwrap();
        let e = Dataset::load(&dir).unwrap_err().to_string();
        assert!(e.contains("ink.bin") && e.contains("bytes"), "{e}");
        std::fs::remove_file(dir.join("ink.bin")).unwrap();
        let e = Dataset::load(&dir).unwrap_err().to_string();
        assert!(e.contains("ink.bin"), "{e}");
        // A dataset prepared before online features (no ink_dim, no ink.bin) still loads.
        let meta = std::fs::read_to_string(dir.join("dataset.json")).unwrap();
        let old = meta.replace(&format!("  \"ink_dim\": {INK_DIM},\n"), "");
        assert_ne!(old, meta);
        std::fs::write(dir.join("dataset.json"), &old).unwrap();
        let before = Dataset::load(&dir).unwrap();
        assert_eq!(before.meta.ink_dim, 0);
        assert!(before
            .expressions
            .iter()
            .flat_map(|e| &e.symbols)
            .all(|s| s.ink.is_empty()));
        std::fs::write(dir.join("dataset.json"), &meta).unwrap();
        std::fs::write(dir.join("ink.bin"), &ink).unwrap();

        // A newer format version.
        let meta = std::fs::read_to_string(dir.join("dataset.json")).unwrap();
        std::fs::write(
            dir.join("dataset.json"),
            meta.replace("\"format_version\": 1", "\"format_version\": 9"),
        )
        .unwrap();
        assert!(Dataset::load(&dir)
            .unwrap_err()
            .to_string()
            .contains("format version 9"));
        std::fs::write(dir.join("dataset.json"), &meta).unwrap();
        assert!(Dataset::load(&dir).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
