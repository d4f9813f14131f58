//! The scene and object databases on disk: few large files, random access by frame, standard
//! encodings, checksums, atomic writes.
//!
//! ```text
//! DB/db.json                      manifest: finished segments (written last, atomically)
//! DB/scenes/<segment>.pack        blobs: JPEG images, 16-bit PNG depth (m × 256), PNG masks,
//!                                 PNG freespace maps, cropped empty-scene patches (JPEG + PNG)
//! DB/scenes/<segment>.json        index: per frame pose, ground plane, labels, per camera the
//!                                 working pinhole and the blobs (offset, length, CRC32C, type)
//! DB/objects/<segment>.pack       blobs: .npy point models (float32 N×3, box frame) and colours
//!                                 (uint8 N×3)
//! DB/objects/<segment>.json       index: per object class, box, source frame and cameras, track
//!                                 id, quality figures, sparse-supervision flag, blobs
//! ```
//!
//! Each blob is a complete file in a standard format: `dd`/any reader with the offset and length
//! gets a PNG, JPEG or .npy that standard tools open. A segment's files are renamed into place
//! only when complete, and the manifest is rewritten after them, so a crash leaves either the old
//! database or the new one, and a rerun skips the finished segments.

use ringaug_decode::AtomicFile;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Why the database could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum DbError {
    /// File system error.
    #[error("{path}: {source}", path = path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A JSON file is malformed.
    #[error("{path}: {message}", path = path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// A blob's checksum does not match.
    #[error("{path}: blob at offset {offset} ({length} bytes) fails its CRC32C check", path = path.display())]
    Checksum {
        /// The pack file.
        path: PathBuf,
        /// Offset.
        offset: u64,
        /// Length.
        length: u64,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DbError + '_ {
    move |source| DbError::Io { path: path.to_path_buf(), source }
}

/// Where a blob lives in its pack.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Blob {
    /// Byte offset in the pack.
    pub offset: u64,
    /// Length (bytes).
    pub length: u64,
    /// CRC32C of the bytes.
    pub crc32c: u32,
    /// Media type: `image/jpeg`, `image/png`, `application/x-npy`.
    pub media: String,
}

/// Appends blobs to a pack file (atomically renamed on `finish`).
pub struct PackWriter {
    file: AtomicFile,
    path: PathBuf,
    offset: u64,
}

impl PackWriter {
    /// Start writing `path`.
    pub fn create(path: &Path) -> Result<Self, DbError> {
        Ok(Self { file: AtomicFile::create(path).map_err(io(path))?, path: path.to_path_buf(), offset: 0 })
    }

    /// Append one blob.
    pub fn put(&mut self, bytes: &[u8], media: &str) -> Result<Blob, DbError> {
        self.file.write_all(bytes).map_err(io(&self.path))?;
        let blob = Blob {
            offset: self.offset,
            length: bytes.len() as u64,
            crc32c: crc32c::crc32c(bytes),
            media: media.into(),
        };
        self.offset += bytes.len() as u64;
        Ok(blob)
    }

    /// Bytes written so far.
    pub fn bytes(&self) -> u64 {
        self.offset
    }

    /// Flush, sync and rename into place.
    pub fn finish(self) -> Result<u64, DbError> {
        self.file.commit().map_err(io(&self.path))?;
        Ok(self.offset)
    }
}

/// Read a blob from a pack, checking its CRC.
pub fn read_blob(pack: &Path, blob: &Blob) -> Result<Vec<u8>, DbError> {
    let mut f = std::fs::File::open(pack).map_err(io(pack))?;
    f.seek(SeekFrom::Start(blob.offset)).map_err(io(pack))?;
    let len = usize::try_from(blob.length).map_err(|_| DbError::Checksum {
        path: pack.into(),
        offset: blob.offset,
        length: blob.length,
    })?;
    let mut buf = vec![0u8; len];
    f.read_exact(&mut buf).map_err(io(pack))?;
    if crc32c::crc32c(&buf) != blob.crc32c {
        return Err(DbError::Checksum { path: pack.to_path_buf(), offset: blob.offset, length: blob.length });
    }
    Ok(buf)
}

/// Write JSON atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<u64, DbError> {
    let bytes = serde_json::to_vec_pretty(value)
        .map_err(|e| DbError::Json { path: path.into(), message: e.to_string() })?;
    ringaug_decode::encode::write_atomic(path, &bytes).map_err(io(path))?;
    Ok(bytes.len() as u64)
}

/// Read JSON.
pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, DbError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    serde_json::from_slice(&bytes).map_err(|e| DbError::Json { path: path.into(), message: e.to_string() })
}

/// A `.npy` (format 1.0) of a row-major array with NumPy dtype `descr` (e.g. `<f4`, `|u1`).
pub fn npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text =
        if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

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

    /// Load, or an empty manifest for a new database.
    pub fn load(db: &Path) -> Result<Self, DbError> {
        let p = Self::path(db);
        if p.exists() { read_json(&p) } else { Ok(Self { version: 1, ..Self::default() }) }
    }

    /// Add or replace a segment, keep the list sorted, write atomically.
    pub fn record(&mut self, db: &Path, entry: SegmentEntry) -> Result<(), DbError> {
        self.segments.retain(|s| s.segment != entry.segment);
        self.segments.push(entry);
        self.segments.sort_by(|a, b| a.segment.cmp(&b.segment));
        write_json(&Self::path(db), self).map(|_| ())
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
