//! The manifest of a prepared cache (SPEC 3.3): one row per clip — clip, dataset kind,
//! persons, source files, frames, seconds, split and notes (trimming, skipped parts) — written
//! as `manifest.csv` and `manifest.parquet` with polars, atomically.

use dyad_fs::atomic::write_atomic;
use polars::prelude::*;
use std::path::Path;

/// One clip's row.
#[derive(Debug, Clone, PartialEq)]
pub struct ManifestRow {
    pub clip: String,
    pub kind: String,
    /// Actor ids, `+`-separated.
    pub persons: String,
    /// Source files, `;`-separated.
    pub files: String,
    pub frames: u64,
    pub seconds: f64,
    pub split: String,
    pub notes: String,
}

/// Why the manifest could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    #[error("cannot build the manifest table: {0}")]
    Polars(#[from] PolarsError),
    #[error("cannot write {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

/// The rows as a polars table.
pub fn manifest_frame(rows: &[ManifestRow]) -> Result<DataFrame, ManifestError> {
    let col = |f: fn(&ManifestRow) -> &str| {
        rows.iter()
            .map(|r| f(r).to_string())
            .collect::<Vec<String>>()
    };
    Ok(df!(
        "clip" => col(|r| &r.clip),
        "kind" => col(|r| &r.kind),
        "persons" => col(|r| &r.persons),
        "files" => col(|r| &r.files),
        "frames" => rows.iter().map(|r| r.frames).collect::<Vec<u64>>(),
        "seconds" => rows.iter().map(|r| r.seconds).collect::<Vec<f64>>(),
        "split" => col(|r| &r.split),
        "notes" => col(|r| &r.notes),
    )?)
}

/// Writes `manifest.csv` and `manifest.parquet` into `dir`.
pub fn write_manifest(dir: &Path, rows: &[ManifestRow]) -> Result<DataFrame, ManifestError> {
    let mut df = manifest_frame(rows)?;
    let mut csv = Vec::new();
    CsvWriter::new(&mut csv)
        .include_header(true)
        .finish(&mut df)?;
    let mut parquet = Vec::new();
    ParquetWriter::new(&mut parquet).finish(&mut df)?;
    for (name, bytes) in [("manifest.csv", csv), ("manifest.parquet", parquet)] {
        let path = dir.join(name);
        write_atomic(&path, &bytes).map_err(|source| ManifestError::Io {
            path: path.display().to_string(),
            source,
        })?;
    }
    Ok(df)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_and_parquet_hold_the_rows() {
        let d = tempfile::tempdir().unwrap();
        let rows = vec![
            ManifestRow {
                clip: "a".into(),
                kind: "interact".into(),
                persons: "A01+A02".into(),
                files: "x.bvh;y.bvh".into(),
                frames: 300,
                seconds: 10.0,
                split: "train".into(),
                notes: "".into(),
            },
            ManifestRow {
                clip: "b, with comma".into(),
                kind: "beat".into(),
                persons: "1".into(),
                files: "b.bvh".into(),
                frames: 30,
                seconds: 1.0,
                split: "test".into(),
                notes: "audio trimmed by 3 frames".into(),
            },
        ];
        write_manifest(d.path(), &rows).unwrap();
        let csv = std::fs::read_to_string(d.path().join("manifest.csv")).unwrap();
        assert!(csv.starts_with("clip,kind,persons,files,frames,seconds,split,notes"));
        assert!(csv.contains("\"b, with comma\""));
        let file = std::fs::File::open(d.path().join("manifest.parquet")).unwrap();
        let back = ParquetReader::new(file).finish().unwrap();
        assert_eq!(back.height(), 2);
        assert_eq!(
            back.column("frames").unwrap().u64().unwrap().get(0),
            Some(300)
        );
        assert_eq!(
            back.column("notes").unwrap().str().unwrap().get(1),
            Some("audio trimmed by 3 frames")
        );
    }
}
