//! # ringaug db
//!
//! The one owner of the scene and object databases' format (`docs/formats.md`): every on-disk
//! type, the containers they live in, and the format version. `ringaug-decompose` writes
//! through it; `ringaug-recompose` reads through it and needs nothing of the decomposition.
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
//!
//! * [`pack`]: pack files, blobs and their checksums, JSON files, `.npy` arrays; [`DbError`].
//! * [`manifest`]: `db.json`, [`FORMAT_VERSION`], `ringaug db info`.
//! * [`records`]: the scene and object index records.
//! * [`model`]: object point models and the mesh rebuilt from their source pixels.

pub mod manifest;
pub mod model;
pub mod pack;
pub mod records;

pub use manifest::{DbInfo, FORMAT_VERSION, Manifest, SegmentEntry, info};
pub use model::{ModelParams, ObjectModel};
pub use pack::{Blob, DbError, PackWriter, read_blob, read_json, write_json};
