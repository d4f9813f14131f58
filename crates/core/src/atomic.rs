//! Files that appear only when complete, their leftovers, and locks: how every stage writes.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// This machine's name (Linux: the kernel's hostname; "host" elsewhere), in temporary names so
/// that writers on several machines sharing a file system tell their temporaries apart.
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().chars().filter(|c| c.is_ascii_alphanumeric() || *c == '.' || *c == '_').collect())
        .ok()
        .filter(|h: &String| !h.is_empty())
        .unwrap_or_else(|| "host".to_string())
}

/// Remove, under `root` (recursively), the temporaries [`AtomicFile`] left behind by processes
/// of this host that were killed (`.NAME.tmp-HOST-PID` whose process is gone); those of live
/// processes and of other hosts stay. Returns how many were removed.
pub fn remove_stale_temporaries(root: &Path) -> std::io::Result<usize> {
    let host = host_name();
    let mut removed = 0;
    let mut dirs = vec![root.to_path_buf()];
    while let Some(d) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries {
            let e = e?;
            let p = e.path();
            if e.file_type()?.is_dir() {
                dirs.push(p);
                continue;
            }
            let name = e.file_name().to_string_lossy().into_owned();
            let Some((h, pid)) = name
                .strip_prefix('.')
                .and_then(|n| n.rsplit_once(".tmp-"))
                .and_then(|(_, tag)| tag.rsplit_once('-'))
            else {
                continue;
            };
            let alive = pid
                .parse::<u32>()
                .is_ok_and(|p| p == std::process::id() || Path::new(&format!("/proc/{p}")).exists());
            if h == host && !alive {
                std::fs::remove_file(&p)?;
                removed += 1;
            }
        }
    }
    Ok(removed)
}

/// An exclusive advisory lock on `path` (created empty if absent), held until the returned file
/// is dropped: writers of a shared folder (processes, or machines on a shared file system) take
/// turns with it.
pub fn lock_file(path: &Path) -> std::io::Result<File> {
    let f = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(path)?;
    f.lock()?;
    Ok(f)
}

/// A file that appears at its final path only when complete: written to a temporary sibling,
/// fsynced, then renamed over the target. Dropping it without [`AtomicFile::commit`] removes the
/// temporary, so a crash never leaves a half-written file under the final name.
pub struct AtomicFile {
    target: PathBuf,
    temp: PathBuf,
    writer: Option<BufWriter<File>>,
    /// Renamed into place: the temporary no longer exists.
    renamed: bool,
}

impl AtomicFile {
    /// Start writing `target`.
    pub fn create(target: &Path) -> std::io::Result<Self> {
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let temp = target.with_file_name(format!(".{name}.tmp-{}-{}", host_name(), std::process::id()));
        let file = File::create(&temp)?;
        Ok(Self {
            target: target.to_path_buf(),
            temp,
            writer: Some(BufWriter::with_capacity(1 << 20, file)),
            renamed: false,
        })
    }

    /// Finish: flush, sync and rename into place. On any error (a full disk shows up here, when
    /// the buffer is flushed) the temporary is removed and the target is left as it was.
    pub fn commit(mut self) -> std::io::Result<()> {
        if let Some(w) = self.writer.take() {
            let file = w.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
        }
        std::fs::rename(&self.temp, &self.target)?;
        self.renamed = true;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.writer {
            Some(w) => w.write(buf),
            None => Err(std::io::Error::other("atomic file already committed")),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.writer {
            Some(w) => w.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // Close before unlinking; a commit that failed half-way lands here too.
        drop(self.writer.take());
        if !self.renamed {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}
