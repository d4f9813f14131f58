//! `db.json`: the format version and the finished segments, updated under the database's lock.

use crate::pack::{DbError, read_json, write_json};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DbError + '_ {
    move |source| DbError::Io { path: path.to_path_buf(), source }
}

/// The database format version this build reads and writes. Version 2 added the object
/// models' footprints and source pixels.
pub const FORMAT_VERSION: u32 = 2;

/// One finished segment in the manifest.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SegmentEntry {
    /// Segment id.
    pub segment: String,
    /// The TFRecord it came from.
    pub source: String,
    /// Frames.
    pub frames: usize,
    /// Objects in the object database.
    pub objects: usize,
    /// Objects per class.
    pub objects_by_class: BTreeMap<String, usize>,
    /// Freespace maps stored.
    pub freespace_maps: usize,
    /// Bytes of this segment's files.
    pub bytes: u64,
    /// Sparse supervision: this segment keeps all its annotations.
    pub fully_annotated: bool,
}

/// `db.json`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    /// Format version.
    pub version: u32,
    /// Whether the database was built with sparse supervision.
    pub sparse: bool,
    /// Finished segments, sorted by name.
    pub segments: Vec<SegmentEntry>,
}

impl Manifest {
    /// The manifest path of a database.
    pub fn path(db: &Path) -> PathBuf {
        db.join("db.json")
    }

    /// Load, or an empty manifest for a new database. A database of another format version
    /// is refused.
    pub fn load(db: &Path) -> Result<Self, DbError> {
        let p = Self::path(db);
        if !p.exists() {
            return Ok(Self { version: FORMAT_VERSION, ..Self::default() });
        }
        #[derive(Deserialize)]
        struct VersionOnly {
            version: u32,
        }
        let v: VersionOnly = read_json(&p)?;
        if v.version != FORMAT_VERSION {
            return Err(DbError::Version { path: p, found: v.version, expected: FORMAT_VERSION });
        }
        read_json(&p)
    }

    /// Under the database's lock (`db.lock`, an advisory file lock, so builds of several
    /// shards into one database, processes or machines on a shared file system, never lose each
    /// other's segments): load the manifest, apply `f`, write it atomically.
    pub fn update(db: &Path, f: impl FnOnce(&mut Self)) -> Result<Self, DbError> {
        std::fs::create_dir_all(db).map_err(io(db))?;
        let lock_path = db.join("db.lock");
        let lock = ringaug_core::lock_file(&lock_path).map_err(io(&lock_path))?;
        let mut m = Self::load(db)?;
        f(&mut m);
        let written = write_json(&Self::path(db), &m).map(|_| m);
        // Closing the file releases the lock.
        drop(lock);
        written
    }

    /// Add or replace a segment, keeping the list sorted by name.
    pub fn insert(&mut self, entry: SegmentEntry) {
        self.segments.retain(|s| s.segment != entry.segment);
        self.segments.push(entry);
        self.segments.sort_by(|a, b| a.segment.cmp(&b.segment));
    }
}

/// `ringaug db info --json`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct DbInfo {
    /// Segments.
    pub segments: usize,
    /// Frames.
    pub frames: usize,
    /// Objects.
    pub objects: usize,
    /// Objects per class.
    pub objects_by_class: BTreeMap<String, usize>,
    /// Bytes on disk.
    pub bytes: u64,
    /// Freespace maps.
    pub freespace_maps: usize,
}

/// Summarise a database.
pub fn info(db: &Path) -> Result<DbInfo, DbError> {
    let p = Manifest::path(db);
    if !p.exists() {
        return Err(DbError::Io {
            path: p,
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "not a ringaug database (no db.json)"),
        });
    }
    let m = Manifest::load(db)?;
    let mut by_class = BTreeMap::new();
    for s in &m.segments {
        for (k, v) in &s.objects_by_class {
            *by_class.entry(k.clone()).or_default() += v;
        }
    }
    let manifest_bytes = std::fs::metadata(&p).map_err(io(&p))?.len();
    Ok(DbInfo {
        segments: m.segments.len(),
        frames: m.segments.iter().map(|s| s.frames).sum(),
        objects: m.segments.iter().map(|s| s.objects).sum(),
        objects_by_class: by_class,
        bytes: m.segments.iter().map(|s| s.bytes).sum::<u64>() + manifest_bytes,
        freespace_maps: m.segments.iter().map(|s| s.freespace_maps).sum(),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn an_older_format_is_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("db.json"), br#"{"version": 1, "sparse": false, "segments": []}"#)
            .unwrap();
        let e = Manifest::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains("format version 1") && e.contains("db.json"), "{e}");
    }
}
