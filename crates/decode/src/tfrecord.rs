//! TFRecord framing: a streaming reader and a writer.
//!
//! A file is a concatenation of records, each
//! `u64 LE length | masked CRC32C(length bytes) | payload | masked CRC32C(payload)`, where
//! `mask(c) = rotate_right(c, 15) + 0xA282EAD8`. There is no header, footer or index.
//!
//! The reader streams: one record is in memory at a time, and the length is checked against its
//! CRC and a sanity cap *before* anything is allocated. Every error names the file, the record
//! index and the byte offset where the record starts. With [`ReaderOptions::skip_corrupt`] a
//! record with a bad payload CRC is reported and skipped, and after a corrupt length the reader
//! scans forward for the next position whose length CRC checks out.

use std::fs::File;
use std::io::{BufReader, ErrorKind, Read, Write};
use std::path::{Path, PathBuf};

const MASK_DELTA: u32 = 0xA282_EAD8;
const HEADER_BYTES: usize = 12;

/// The masked CRC32C that TFRecord stores.
pub fn masked_crc32c(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(MASK_DELTA)
}

/// How the reader treats bad input.
#[derive(Clone, Copy, Debug)]
pub struct ReaderOptions {
    /// Largest payload accepted (bytes). A Waymo frame with LiDAR is a few MB; the default,
    /// 256 MiB, rejects absurd lengths before allocating.
    pub max_record_bytes: u64,
    /// Report a corrupt record and continue with the next one instead of stopping.
    pub skip_corrupt: bool,
}

impl Default for ReaderOptions {
    fn default() -> Self {
        Self { max_record_bytes: 256 << 20, skip_corrupt: false }
    }
}

/// What is wrong with a record.
#[derive(Debug, thiserror::Error)]
pub enum RecordErrorKind {
    /// Reading the file failed.
    #[error("I/O error: {0}")]
    Io(#[from] std::io::Error),
    /// The CRC of the 8 length bytes does not match.
    #[error("length CRC mismatch (stored {stored:#010x}, computed {computed:#010x})")]
    LengthCrc {
        /// Masked CRC stored in the file.
        stored: u32,
        /// Masked CRC of the length bytes read.
        computed: u32,
    },
    /// The CRC of the payload does not match.
    #[error("payload CRC mismatch (stored {stored:#010x}, computed {computed:#010x})")]
    DataCrc {
        /// Masked CRC stored in the file.
        stored: u32,
        /// Masked CRC of the payload read.
        computed: u32,
    },
    /// The length passed its CRC but exceeds the sanity cap.
    #[error("record length {length} exceeds the limit of {max} bytes")]
    TooLong {
        /// Declared payload length.
        length: u64,
        /// Configured cap.
        max: u64,
    },
    /// The file does not start with a TFRecord header: not a TFRecord file at all.
    #[error("not a TFRecord file ({why})")]
    NotTfrecord {
        /// What its first bytes are.
        why: String,
    },
    /// The file ends inside a record.
    #[error("truncated record: needed {needed} more bytes, file has {available}")]
    Truncated {
        /// Bytes still needed to complete the record.
        needed: u64,
        /// Bytes that were left.
        available: u64,
    },
}

/// A bad record, located in its file.
#[derive(Debug, thiserror::Error)]
#[error("{path}: record {index} at byte offset {offset}: {kind}", path = path.display())]
pub struct RecordError {
    /// The file.
    pub path: PathBuf,
    /// Index of the record in the file (0-based, counting records seen so far).
    pub index: u64,
    /// Byte offset of the start of the record.
    pub offset: u64,
    /// What went wrong.
    #[source]
    pub kind: RecordErrorKind,
}

impl RecordError {
    /// Whether the reader can go on after this error (only with `skip_corrupt`).
    pub fn is_recoverable(&self) -> bool {
        matches!(
            self.kind,
            RecordErrorKind::DataCrc { .. }
                | RecordErrorKind::LengthCrc { .. }
                | RecordErrorKind::TooLong { .. }
        )
    }
}

/// One record's payload and where it was found.
#[derive(Debug, Clone)]
pub struct Record {
    /// Index in the file.
    pub index: u64,
    /// Byte offset of the record header.
    pub offset: u64,
    /// The payload.
    pub data: Vec<u8>,
}

/// A streaming TFRecord reader; an iterator of records.
pub struct RecordReader<R: Read> {
    inner: R,
    path: PathBuf,
    options: ReaderOptions,
    offset: u64,
    index: u64,
    done: bool,
    /// Set after a length error: the next read scans for a valid header from `offset`.
    resync: bool,
    /// Bytes already read from `inner` that belong at `offset` (after a bad header).
    pending: Vec<u8>,
}

/// Open `path` for streaming.
pub fn open(path: &Path, options: ReaderOptions) -> Result<RecordReader<BufReader<File>>, RecordError> {
    let file = File::open(path).map_err(|e| RecordError {
        path: path.to_path_buf(),
        index: 0,
        offset: 0,
        kind: RecordErrorKind::Io(e),
    })?;
    Ok(RecordReader::new(BufReader::with_capacity(1 << 20, file), path, options))
}

/// Read as many bytes as possible into `buf`; returns how many were read (short only at EOF).
fn read_full<R: Read>(r: &mut R, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match r.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

fn header_is_valid(header: &[u8; HEADER_BYTES], max: u64) -> Option<u64> {
    let length = u64::from_le_bytes(header[0..8].try_into().ok()?);
    let stored = u32::from_le_bytes(header[8..12].try_into().ok()?);
    (masked_crc32c(&header[0..8]) == stored && length <= max).then_some(length)
}

impl<R: Read> RecordReader<R> {
    /// Wrap a byte stream; `path` is used in error messages.
    pub fn new(inner: R, path: &Path, options: ReaderOptions) -> Self {
        Self {
            inner,
            path: path.to_path_buf(),
            options,
            offset: 0,
            index: 0,
            done: false,
            resync: false,
            pending: Vec::new(),
        }
    }

    /// Fill `buf` from the pushed-back bytes first, then from the stream.
    fn fill(&mut self, buf: &mut [u8]) -> Result<usize, RecordError> {
        let from_pending = self.pending.len().min(buf.len());
        buf[..from_pending].copy_from_slice(&self.pending[..from_pending]);
        self.pending.drain(..from_pending);
        let rest = read_full(&mut self.inner, &mut buf[from_pending..])
            .map_err(|e| self.error(self.offset, e.into()))?;
        Ok(from_pending + rest)
    }

    /// Byte offset of the next record.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    fn error(&self, offset: u64, kind: RecordErrorKind) -> RecordError {
        RecordError { path: self.path.clone(), index: self.index, offset, kind }
    }

    /// Slide forward one byte at a time until a header with a valid length CRC appears.
    /// Returns the header and its offset, or `None` at EOF.
    fn scan_for_header(&mut self) -> Result<Option<[u8; HEADER_BYTES]>, RecordError> {
        let mut window = [0u8; HEADER_BYTES];
        let got = self.fill(&mut window)?;
        if got < HEADER_BYTES {
            self.offset += got as u64;
            return Ok(None);
        }
        loop {
            if header_is_valid(&window, self.options.max_record_bytes).is_some() {
                return Ok(Some(window));
            }
            let mut next = [0u8; 1];
            let got = self.fill(&mut next)?;
            if got == 0 {
                self.offset += HEADER_BYTES as u64;
                return Ok(None);
            }
            window.copy_within(1.., 0);
            window[HEADER_BYTES - 1] = next[0];
            self.offset += 1;
        }
    }

    fn read_header(&mut self) -> Result<Option<[u8; HEADER_BYTES]>, RecordError> {
        if std::mem::take(&mut self.resync) {
            return self.scan_for_header();
        }
        let mut header = [0u8; HEADER_BYTES];
        let got = self.fill(&mut header)?;
        match got {
            0 => Ok(None),
            n if n < HEADER_BYTES && self.offset == 0 => {
                self.done = true;
                let why = format!("{n} bytes, shorter than one record header");
                Err(self.error(0, RecordErrorKind::NotTfrecord { why }))
            }
            n if n < HEADER_BYTES => {
                self.done = true;
                Err(self.error(
                    self.offset,
                    RecordErrorKind::Truncated { needed: (HEADER_BYTES - n) as u64, available: 0 },
                ))
            }
            _ => Ok(Some(header)),
        }
    }

    /// After a header that cannot be trusted, resume the scan one byte after its start.
    fn push_back_after_bad_header(&mut self, header: &[u8; HEADER_BYTES]) {
        let mut pending = header[1..].to_vec();
        pending.append(&mut self.pending);
        self.pending = pending;
        self.offset += 1;
        self.resync = true;
    }

    fn next_record(&mut self) -> Result<Option<Record>, RecordError> {
        let Some(header) = self.read_header()? else {
            return Ok(None);
        };
        let start = self.offset;
        let length = u64::from_le_bytes(header[0..8].try_into().unwrap_or_default());
        let stored = u32::from_le_bytes(header[8..12].try_into().unwrap_or_default());
        let computed = masked_crc32c(&header[0..8]);
        if stored != computed && start == 0 && self.index == 0 && !self.options.skip_corrupt {
            // Not one valid record yet: most likely a file of another kind (with skip_corrupt,
            // a damaged first header is skipped like any other).
            self.done = true;
            let why = "its first 12 bytes are not a record header: the length CRC does not match".to_string();
            return Err(self.error(start, RecordErrorKind::NotTfrecord { why }));
        }
        if stored != computed {
            self.push_back_after_bad_header(&header);
            return Err(self.error(start, RecordErrorKind::LengthCrc { stored, computed }));
        }
        if length > self.options.max_record_bytes {
            self.push_back_after_bad_header(&header);
            return Err(
                self.error(start, RecordErrorKind::TooLong { length, max: self.options.max_record_bytes })
            );
        }
        // The length is trusted now (CRC checked, capped), so allocating it is safe.
        let mut data = vec![0u8; length as usize];
        let got = self.fill(&mut data)?;
        let mut footer = [0u8; 4];
        let got_footer = if got == data.len() { self.fill(&mut footer)? } else { 0 };
        if got < data.len() || got_footer < 4 {
            self.done = true;
            let needed = (length - got as u64) + (4 - got_footer as u64);
            return Err(self
                .error(start, RecordErrorKind::Truncated { needed, available: (got + got_footer) as u64 }));
        }
        self.offset = start + HEADER_BYTES as u64 + length + 4;
        let index = self.index;
        self.index += 1;
        let stored = u32::from_le_bytes(footer);
        let computed = masked_crc32c(&data);
        if stored != computed {
            return Err(RecordError {
                path: self.path.clone(),
                index,
                offset: start,
                kind: RecordErrorKind::DataCrc { stored, computed },
            });
        }
        Ok(Some(Record { index, offset: start, data }))
    }
}

impl<R: Read> Iterator for RecordReader<R> {
    type Item = Result<Record, RecordError>;

    /// Yields records in order. After an error the iterator ends, unless `skip_corrupt` is set
    /// and the error is recoverable, in which case the next call continues past the bad record.
    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_record() {
            Ok(Some(r)) => Some(Ok(r)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                if !(self.options.skip_corrupt && e.is_recoverable()) {
                    self.done = true;
                }
                Some(Err(e))
            }
        }
    }
}

/// Writes TFRecord framing.
pub struct RecordWriter<W: Write> {
    inner: W,
    records: u64,
    bytes: u64,
}

impl<W: Write> RecordWriter<W> {
    /// Wrap a byte sink.
    pub fn new(inner: W) -> Self {
        Self { inner, records: 0, bytes: 0 }
    }

    /// Append one record.
    pub fn write(&mut self, payload: &[u8]) -> std::io::Result<()> {
        let len = (payload.len() as u64).to_le_bytes();
        self.inner.write_all(&len)?;
        self.inner.write_all(&masked_crc32c(&len).to_le_bytes())?;
        self.inner.write_all(payload)?;
        self.inner.write_all(&masked_crc32c(payload).to_le_bytes())?;
        self.records += 1;
        self.bytes += payload.len() as u64 + 16;
        Ok(())
    }

    /// Records written so far.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Bytes written so far.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// Flush and return the sink.
    pub fn into_inner(mut self) -> std::io::Result<W> {
        self.inner.flush()?;
        Ok(self.inner)
    }
}
