//! Pack files and their blobs, JSON indexes, `.npy` arrays: the containers of both databases.
//!
//! ```text
//! DB/db.json                      manifest: finished segments (written last, atomically)
//! DB/scenes/<segment>.pack        blobs: JPEG images, 16-bit PNG depth (m × 256), PNG masks,
//!                                 PNG freespace maps, empty scenes (JPEG + PNG, whole frames)
//! DB/scenes/<segment>.json        index: per frame pose, ground plane, labels, per camera the
//!                                 working pinhole and the blobs (offset, length, CRC32C, type)
//! DB/objects/<segment>.pack       blobs: .npy point models (float32 N×3, box frame), colours
//!                                 (uint8 N×3), footprints (float32 N, m) and source pixels
//!                                 (uint16 N×3: camera, column, row; the mesh is rebuilt from them)
//! DB/objects/<segment>.json       index: per object class, box, source frame and cameras, track
//!                                 id, quality figures, sparse-supervision flag, blobs
//! ```
//!
//! Each blob is a complete file in a standard format: `dd`/any reader with the offset and length
//! gets a PNG, JPEG or .npy that standard tools open. A segment's files are renamed into place
//! only when complete, and the manifest is rewritten after them, so a crash leaves either the old
//! database or the new one, and a rerun skips the finished segments.

use ringaug_core::AtomicFile;
use serde::{Deserialize, Serialize};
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
    /// The database was written in another format version.
    #[error(
        "{path}: database format version {found}, but this ringaug reads version {expected}; rebuild it with `ringaug build` into a new folder",
        path = path.display()
    )]
    Version {
        /// The manifest.
        path: PathBuf,
        /// Version found.
        found: u32,
        /// Version this build reads and writes.
        expected: u32,
    },
    /// A `.npy` blob is not what the index says it is.
    #[error("{path}: blob at offset {offset}: {message}", path = path.display())]
    Npy {
        /// The pack file.
        path: PathBuf,
        /// Offset of the blob.
        offset: u64,
        /// What is wrong.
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
    // The index's claim is checked against the pack before anything is allocated.
    let size = f.metadata().map_err(io(pack))?.len();
    let fits = blob.offset.checked_add(blob.length).is_some_and(|end| end <= size);
    let len = usize::try_from(blob.length).ok().filter(|_| fits).ok_or_else(|| DbError::Io {
        path: pack.into(),
        source: std::io::Error::new(
            std::io::ErrorKind::UnexpectedEof,
            format!(
                "the index names bytes {}..{} but the pack holds {size} (cut short or not this index's pack)",
                blob.offset,
                blob.offset.saturating_add(blob.length)
            ),
        ),
    })?;
    f.seek(SeekFrom::Start(blob.offset)).map_err(io(pack))?;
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
    ringaug_core::encode::write_atomic(path, &bytes).map_err(io(path))?;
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

/// A parsed `.npy` (format 1.0 or 2.0, C order): its dtype, shape and raw little-endian data.
#[derive(Debug, PartialEq)]
pub struct Npy<'a> {
    /// NumPy dtype string, e.g. `<f4`.
    pub descr: String,
    /// Shape.
    pub shape: Vec<usize>,
    /// Row-major element bytes.
    pub data: &'a [u8],
}

/// Parse a `.npy` written by [`npy`] (or NumPy): the header's dtype, order and shape are checked
/// against the data length.
pub fn parse_npy(bytes: &[u8]) -> Result<Npy<'_>, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a .npy file".into());
    }
    let (header_len, start) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => {
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let header = bytes
        .get(start..start + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or("truncated or non-text .npy header")?;
    let field = |key: &str| -> Option<&str> {
        let at = header.find(&format!("'{key}'"))? + key.len() + 2;
        Some(header[at..].trim_start().strip_prefix(':')?.trim_start())
    };
    let descr = field("descr")
        .and_then(|v| v.strip_prefix('\''))
        .and_then(|v| v.split('\'').next())
        .ok_or("no dtype in .npy header")?
        .to_string();
    if field("fortran_order").is_some_and(|v| v.starts_with("True")) {
        return Err("Fortran-order .npy is not supported".into());
    }
    let shape_text = field("shape")
        .and_then(|v| v.strip_prefix('('))
        .and_then(|v| v.split(')').next())
        .ok_or("no shape in .npy header")?;
    let shape = shape_text
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| t.parse::<usize>().map_err(|_| format!("bad .npy dimension {t:?}")))
        .collect::<Result<Vec<_>, _>>()?;
    let item = match descr.as_str() {
        "|u1" | "<u1" | "|i1" => 1,
        "<u2" | "<i2" => 2,
        "<f4" | "<u4" | "<i4" => 4,
        "<f8" | "<u8" | "<i8" => 8,
        d => return Err(format!("unsupported .npy dtype {d}")),
    };
    let n = shape.iter().try_fold(item, |a: usize, d| a.checked_mul(*d)).ok_or(".npy shape overflows")?;
    let data = &bytes[start + header_len..];
    if data.len() != n {
        return Err(format!("shape {shape:?} of {descr} needs {n} bytes, the blob holds {}", data.len()));
    }
    Ok(Npy { descr, shape, data })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn npy_round_trips_and_rejects_lies() {
        let data: Vec<u8> =
            [1.5f32, -2.0, 3.25, 4.0, 5.0, 6.0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let bytes = npy("<f4", &[2, 3], &data);
        let n = parse_npy(&bytes).unwrap();
        assert_eq!((n.descr.as_str(), n.shape.as_slice(), n.data), ("<f4", &[2usize, 3][..], &data[..]));
        let one = npy("<f4", &[6], &data);
        assert_eq!(parse_npy(&one).unwrap().shape, vec![6]);
        // A header claiming more than the blob holds, and garbage.
        let lie = npy("<f4", &[3, 3], &data);
        assert!(parse_npy(&lie).unwrap_err().contains("needs 36 bytes"));
        assert!(parse_npy(b"hello world").is_err());
        assert!(parse_npy(&bytes[..20]).is_err());
    }
}
