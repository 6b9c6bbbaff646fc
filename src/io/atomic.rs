//! Atomic output: temp file beside the target, then rename; for two-file
//! outputs (`.gltf` + `.bin`, `.npy` + `.json`) both temps first, then both
//! renames, so a failure leaves neither.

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
    let tmp = Staged::new(path)?;
    let mut w = BufWriter::new(tmp.file()?);
    write(&mut w)?;
    let file = w
        .into_inner()
        .map_err(|e| Error::io(Some(path.to_path_buf()), e.into_error()))?;
    tmp.commit_file(file)
}

/// Writes two files that belong together (a document and its sidecar) all
/// or nothing: `write` fills two temporary files, and only when it succeeds
/// and both are synced are they renamed over `first` and `second`. On any
/// error both temporaries are removed; if the second rename fails, the first
/// target is removed again when it did not exist before, so a caller never
/// sees one file without the other.
pub fn atomic_write_pair<F>(first: &Path, second: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write, &mut dyn Write) -> Result<()>,
{
    let (a, b) = (Staged::new(first)?, Staged::new(second)?);
    let mut wa = BufWriter::new(a.file()?);
    let mut wb = BufWriter::new(b.file()?);
    write(&mut wa, &mut wb)?;
    let fa = wa
        .into_inner()
        .map_err(|e| Error::io(Some(first.to_path_buf()), e.into_error()))?;
    let fb = wb
        .into_inner()
        .map_err(|e| Error::io(Some(second.to_path_buf()), e.into_error()))?;
    let first_existed = first.exists();
    let pa = a.prepare(fa)?;
    let pb = b.prepare(fb)?;
    pa.persist(first)
        .map_err(|e| Error::io(Some(first.to_path_buf()), e.error))?;
    if let Err(e) = pb.persist(second) {
        if !first_existed {
            let _ = std::fs::remove_file(first);
        }
        return Err(Error::io(Some(second.to_path_buf()), e.error));
    }
    Ok(())
}

/// A temporary file beside its target, removed on drop unless committed.
struct Staged {
    target: std::path::PathBuf,
    tmp: tempfile::NamedTempFile,
    // Listed for remove_pending_temp_files until the write ends either way.
    _registered: Registered,
}

impl Staged {
    fn new(path: &Path) -> Result<Staged> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let tmp = tempfile::Builder::new()
            .prefix(".prim-tmp-")
            .tempfile_in(dir)
            .map_err(|e| Error::io(Some(dir.to_path_buf()), e))?;
        let _registered = Registered::new(tmp.path());
        Ok(Staged {
            target: path.to_path_buf(),
            tmp,
            _registered,
        })
    }
    /// A second handle on the temporary file, to write through.
    fn file(&self) -> Result<std::fs::File> {
        self.tmp
            .as_file()
            .try_clone()
            .map_err(|e| Error::io(Some(self.target.clone()), e))
    }
    /// Sets the permissions and syncs `file`; the temp path is removed on drop
    /// until it is persisted.
    fn prepare(self, file: std::fs::File) -> Result<tempfile::TempPath> {
        let path = &self.target;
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
        Ok(self.tmp.into_temp_path())
    }
    fn commit_file(self, file: std::fs::File) -> Result<()> {
        let target = self.target.clone();
        self.prepare(file)?
            .persist(&target)
            .map_err(|e| Error::io(Some(target.clone()), e.error))?;
        Ok(())
    }
}

/// Refuses to write any of `outputs` when it is one of `inputs` (the same
/// file by device and inode on Unix, by canonical path elsewhere; a symbolic
/// or hard link to an input counts), so a command never replaces what it
/// reads. Outputs that do not exist yet cannot be inputs.
pub fn check_outputs_distinct(inputs: &[&Path], outputs: &[&Path]) -> Result<()> {
    for out in outputs {
        let Ok(o) = std::fs::metadata(out) else { continue };
        for input in inputs {
            let Ok(i) = std::fs::metadata(input) else { continue };
            if same_file(&o, &i, out, input) {
                return Err(Error::parameter(
                    "output",
                    format!(
                        "{} is the input {}; refusing to overwrite an input",
                        out.display(),
                        input.display()
                    ),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(unix)]
fn same_file(a: &std::fs::Metadata, b: &std::fs::Metadata, _: &Path, _: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_file(_: &std::fs::Metadata, _: &std::fs::Metadata, a: &Path, b: &Path) -> bool {
    matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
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
        let second = dir.path().join("out.json");
        let r = atomic_write_pair(&target, &second, |a, b| {
            a.write_all(b"first")?;
            b.write_all(b"partial")?;
            Err(Error::internal("simulated failure"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert!(!second.exists(), "a failed pair leaves no second file");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "temporary files left behind"
        );
        atomic_write_pair(&target, &second, |a, b| {
            a.write_all(b"A")?;
            Ok(b.write_all(b"B")?)
        })
        .unwrap();
        assert_eq!(std::fs::read(&second).unwrap(), b"B");
        assert!(check_outputs_distinct(&[&target], &[&second]).is_ok());
        std::fs::create_dir(dir.path().join("x")).unwrap();
        assert!(check_outputs_distinct(&[&target], &[&dir.path().join("x/../out.bin")]).is_err());
        // The successful pair replaced the first file too.
        assert_eq!(std::fs::read(&target).unwrap(), b"A");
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
