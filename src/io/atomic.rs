//! Atomic output: temp file beside the target, then rename.

use crate::error::{Error, Result};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporary files of the atomic writes in progress, for
/// [`remove_pending_temp_files`].
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Removes the temporary files of every [`atomic_write`] still in progress.
///
/// A signal handler calls this before the process exits on SIGINT or
/// SIGTERM: destructors do not run then, and an interrupted export would
/// leave a hidden `.prim-tmp-*` file of hundreds of megabytes beside its
/// target. The targets themselves are untouched.
pub fn remove_pending_temp_files() {
    // A poisoned lock still holds the list; removing the files is all we need.
    let pending = PENDING.lock().unwrap_or_else(|e| e.into_inner());
    for p in pending.iter() {
        let _ = std::fs::remove_file(p);
    }
}

/// Keeps a temporary path in [`PENDING`] for as long as it lives.
struct Registered(PathBuf);

impl Registered {
    fn new(path: &Path) -> Registered {
        PENDING
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(path.to_path_buf());
        Registered(path.to_path_buf())
    }
}

impl Drop for Registered {
    fn drop(&mut self) {
        let mut pending = PENDING.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = pending.iter().position(|p| *p == self.0) {
            pending.swap_remove(i);
        }
    }
}

/// Writes `path` atomically: `write` fills a buffered temporary file in the
/// same directory, which is flushed, synced and renamed over `path` only if
/// `write` succeeds. On any error the temporary file is removed and `path`
/// is left as it was.
pub fn atomic_write<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let tmp = tempfile::Builder::new()
        .prefix(".prim-tmp-")
        .tempfile_in(dir)
        .map_err(|e| Error::io(Some(dir.to_path_buf()), e))?;
    let (file, tmp_path) = tmp.into_parts();
    let _registered = Registered::new(&tmp_path);
    let mut w = BufWriter::new(file);
    write(&mut w)?;
    let file = w
        .into_inner()
        .map_err(|e| Error::io(Some(path.to_path_buf()), e.into_error()))?;
    // tempfile creates files readable by the owner only; an output should get
    // the permissions of the file it replaces, or the usual rw-r--r--.
    let perms = match std::fs::metadata(path) {
        Ok(m) => Ok(m.permissions()),
        Err(_) => default_permissions(&file),
    };
    perms
        .and_then(|p| file.set_permissions(p))
        .map_err(|e| Error::io(Some(path.to_path_buf()), e))?;
    file.sync_all().map_err(|e| Error::io(Some(path.to_path_buf()), e))?;
    tmp_path
        .persist(path)
        .map_err(|e| Error::io(Some(path.to_path_buf()), e.error))?;
    Ok(())
}

#[cfg(unix)]
fn default_permissions(_: &std::fs::File) -> std::io::Result<std::fs::Permissions> {
    use std::os::unix::fs::PermissionsExt;
    Ok(std::fs::Permissions::from_mode(0o644))
}

#[cfg(not(unix))]
fn default_permissions(file: &std::fs::File) -> std::io::Result<std::fs::Permissions> {
    file.metadata().map(|m| m.permissions())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_target_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.bin");
        std::fs::write(&target, b"old").unwrap();
        let r = atomic_write(&target, |w| {
            w.write_all(b"partial")?;
            Err(Error::internal("simulated failure"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"old");
        let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(leftovers, 1, "temporary file left behind");
        atomic_write(&target, |w| Ok(w.write_all(b"new")?)).unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let fresh = dir.path().join("fresh.bin");
            atomic_write(&fresh, |w| Ok(w.write_all(b"x")?)).unwrap();
            let mode = std::fs::metadata(&fresh).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o644, "a new output is rw-r--r--");
        }
    }
}
