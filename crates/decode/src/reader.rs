//! Frames from files: records decoded into [`RingFrame`]s, with located errors.

use crate::frame::{FrameError, RingFrame};
use crate::tfrecord::{self, ReaderOptions, RecordError, RecordReader};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// A record that could not be read or a frame that could not be decoded, located in its file.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// Framing or I/O problem.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The record is intact but its payload is not a usable frame.
    #[error("{path}: record {index} at byte offset {offset}: {source}", path = path.display())]
    Frame {
        /// The file.
        path: PathBuf,
        /// Record index.
        index: u64,
        /// Byte offset of the record.
        offset: u64,
        /// What is wrong with the frame.
        #[source]
        source: FrameError,
    },
}

impl DecodeError {
    /// Byte offset of the record at fault.
    pub fn offset(&self) -> u64 {
        match self {
            Self::Record(e) => e.offset,
            Self::Frame { offset, .. } => *offset,
        }
    }
}

/// Streams [`RingFrame`]s from one segment file.
pub struct FrameReader {
    records: RecordReader<BufReader<File>>,
    path: PathBuf,
    skip_corrupt: bool,
    done: bool,
}

impl FrameReader {
    /// Open a segment. With `options.skip_corrupt`, bad records and undecodable frames are
    /// reported and reading continues.
    pub fn open(path: &Path, options: ReaderOptions) -> Result<Self, DecodeError> {
        Ok(Self {
            records: tfrecord::open(path, options)?,
            path: path.to_path_buf(),
            skip_corrupt: options.skip_corrupt,
            done: false,
        })
    }
}

impl FrameReader {
    /// Byte offset of the next record (for progress reporting).
    pub fn offset(&self) -> u64 {
        self.records.offset()
    }
}

impl Iterator for FrameReader {
    type Item = Result<RingFrame, DecodeError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let record = match self.records.next()? {
            Ok(r) => r,
            Err(e) => return Some(Err(e.into())),
        };
        let frame = RingFrame::decode(&record.data).map_err(|source| DecodeError::Frame {
            path: self.path.clone(),
            index: record.index,
            offset: record.offset,
            source,
        });
        // Stop after the first bad frame unless asked to skip.
        self.done = frame.is_err() && !self.skip_corrupt;
        Some(frame)
    }
}
