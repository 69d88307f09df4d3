//! The MCAP file sink: the SDK's `McapWriter` on a `.mcap.part` file that is renamed into place
//! only when complete, with I/O errors latched so that a lost write fails the episode.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};

use foxglove::{Context, McapWriteOptions, McapWriterHandle};
use sim::RecordError;

use crate::METADATA_NAME;

/// The first I/O error the file saw, shared between the writer (inside the SDK) and the sink.
type Latch = Arc<Mutex<Option<String>>>;

/// A file that remembers its first I/O error. The SDK logs sink errors as warnings and goes
/// on; this is how the recorder learns of them (at its next call) and fails instead.
#[derive(Debug)]
struct LatchedFile {
    file: File,
    error: Latch,
}

impl LatchedFile {
    fn latch<T>(&self, result: io::Result<T>) -> io::Result<T> {
        if let Err(e) = &result {
            let mut slot = self.error.lock().unwrap_or_else(PoisonError::into_inner);
            slot.get_or_insert_with(|| e.to_string());
        }
        result
    }
}

impl Write for LatchedFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let r = self.file.write(buf);
        self.latch(r)
    }
    fn flush(&mut self) -> io::Result<()> {
        let r = self.file.flush();
        self.latch(r)
    }
}

impl Seek for LatchedFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let r = self.file.seek(pos);
        self.latch(r)
    }
}

/// An MCAP log being written: `path.with_extension("mcap.part")` until [`FileSink::finish`].
#[derive(Debug)]
pub(crate) struct FileSink {
    handle: Option<McapWriterHandle<BufWriter<LatchedFile>>>,
    path: PathBuf,
    part_path: PathBuf,
    error: Latch,
}

impl FileSink {
    /// Creates the `.part` file and attaches an MCAP writer to `ctx`.
    pub(crate) fn create(ctx: &Arc<Context>, path: &Path) -> Result<Self, RecordError> {
        let part_path = path.with_extension("mcap.part");
        let file = File::create(&part_path).map_err(|e| {
            write_error(path, format!("cannot create {}: {e}", part_path.display()))
        })?;
        let error = Latch::default();
        let file = LatchedFile {
            file,
            error: Arc::clone(&error),
        };
        // Episodes run in parallel: no compression threads per log.
        let options = McapWriteOptions::new().compression_threads(0);
        let handle = ctx
            .mcap_writer_with_options(options)
            .create(BufWriter::new(file))
            .map_err(|e| write_error(path, e))?;
        Ok(FileSink {
            handle: Some(handle),
            path: path.to_path_buf(),
            part_path,
            error,
        })
    }

    /// The final path (complete once `finish` returned).
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// The first write error so far, if any.
    pub(crate) fn check(&self) -> Result<(), RecordError> {
        let slot = self.error.lock().unwrap_or_else(PoisonError::into_inner);
        match slot.as_ref() {
            Some(e) => Err(write_error(&self.path, e)),
            None => Ok(()),
        }
    }

    /// Writes the metadata record, closes the MCAP file, syncs it and renames it into place.
    pub(crate) fn finish(&mut self, metadata: BTreeMap<String, String>) -> Result<(), RecordError> {
        let Some(handle) = self.handle.take() else {
            return Err(write_error(&self.path, "the log is already finished"));
        };
        let err = |e: &dyn std::fmt::Display| write_error(&self.path, e);
        self.check()?;
        handle
            .write_metadata(METADATA_NAME, metadata)
            .map_err(|e| err(&e))?;
        let writer = handle.close().map_err(|e| err(&e))?;
        let file = writer.into_inner().map_err(|e| err(&e.into_error()))?;
        self.check()?;
        file.file.sync_all().map_err(|e| err(&e))?;
        drop(file);
        fs::rename(&self.part_path, &self.path).map_err(|e| {
            write_error(
                &self.path,
                format!("cannot rename {}: {e}", self.part_path.display()),
            )
        })
    }
}

/// A [`RecordError`] about the log at `path`.
pub(crate) fn write_error(path: &Path, message: impl std::fmt::Display) -> RecordError {
    RecordError::Write {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_is_latched() {
        // Linux's /dev/full fails every write with ENOSPC.
        let Ok(file) = fs::OpenOptions::new().write(true).open("/dev/full") else {
            return;
        };
        let error = Latch::default();
        let mut out = BufWriter::new(LatchedFile {
            file,
            error: Arc::clone(&error),
        });
        let _ = out.write_all(&[0; 10_000]);
        let _ = out.flush();
        let latched = error.lock().unwrap().clone();
        assert!(
            latched.as_ref().is_some_and(|e| e.contains("space")),
            "{latched:?}"
        );
    }
}
