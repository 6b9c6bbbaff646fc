//! Conventions every command shares: output checks made before the work,
//! `-` for stdin / stdout, `-q` / `-v`, and error context that names a file
//! once.

use anyhow::Context;
use prim::io::FileFormat;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI8, Ordering};

/// −1 quiet, 0 normal, 1 verbose (set once from the global flags).
static VERBOSITY: AtomicI8 = AtomicI8::new(0);

/// Sets the verbosity from `-q` / `-v`.
pub fn set_verbosity(quiet: bool, verbose: u8) {
    let v = if quiet { -1 } else { verbose.min(1) as i8 };
    VERBOSITY.store(v, Ordering::Relaxed);
}

/// True with `-q`: print nothing but errors (and `--json` reports).
pub fn quiet() -> bool {
    VERBOSITY.load(Ordering::Relaxed) < 0
}

/// True with `-v`: print extra detail (warnings in full, timings).
pub fn verbose() -> bool {
    VERBOSITY.load(Ordering::Relaxed) > 0
}

/// Prints a line on stdout unless `-q`.
#[macro_export]
macro_rules! say {
    ($($t:tt)*) => {
        if !$crate::cli::common::quiet() {
            println!($($t)*);
        }
    };
}

/// Prints a warning on stderr unless `-q`.
pub fn warn(message: impl std::fmt::Display) {
    if !quiet() {
        eprintln!("warning: {message}");
    }
}

/// True for the path `-` (stdin or stdout).
pub fn is_dash(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// What a command may write to an output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputKind {
    /// `.prim` or `.prim.json`.
    Prim,
    /// A mesh: `.obj`, `.stl`, `.gltf`, `.glb`.
    Mesh,
    /// `.png`.
    Png,
    /// Any extension (the command decides later); only the folder is checked.
    Any,
}

impl OutputKind {
    fn accepts(self, path: &Path) -> bool {
        let f = FileFormat::from_path(path);
        match self {
            OutputKind::Prim => f.is_some_and(FileFormat::is_prim),
            OutputKind::Mesh => f.is_some_and(FileFormat::is_mesh),
            OutputKind::Png => has_extension(path, "png"),
            OutputKind::Any => true,
        }
    }
    fn expected(self) -> &'static str {
        match self {
            OutputKind::Prim => ".prim or .prim.json",
            OutputKind::Mesh => ".obj, .stl, .gltf or .glb",
            OutputKind::Png => ".png",
            OutputKind::Any => "any",
        }
    }
}

/// True when `path`'s extension is `ext` (case-insensitive).
pub fn has_extension(path: &Path, ext: &str) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

/// Checks an output path before any work: its extension is one `kind`
/// allows, it is not a directory, and its folder exists. `-` (stdout) passes
/// when `stdout_ok`; then the format is the one `kind` implies.
pub fn check_output(flag: &str, path: &Path, kind: OutputKind, stdout_ok: bool) -> anyhow::Result<()> {
    if is_dash(path) {
        if stdout_ok {
            return Ok(());
        }
        anyhow::bail!("{flag} -: this output cannot go to stdout; give a file name");
    }
    if !kind.accepts(path) {
        anyhow::bail!(
            "{flag} {}: the extension must be {} for this command",
            path.display(),
            kind.expected()
        );
    }
    if path.is_dir() {
        anyhow::bail!("{flag} {}: is a directory", path.display());
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        anyhow::bail!("{flag} {}: the folder {} does not exist", path.display(), dir.display());
    }
    Ok(())
}

/// Reads all of stdin (for an input given as `-`), at most
/// `Limits::DEFAULT.max_alloc` bytes, as for a file.
pub fn read_stdin() -> anyhow::Result<Vec<u8>> {
    let limit = prim::Limits::DEFAULT.max_alloc;
    let mut bytes = Vec::new();
    std::io::stdin()
        .lock()
        .take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .context("reading stdin")?;
    if bytes.len() as u64 > limit {
        anyhow::bail!("reading stdin: more than {limit} bytes (Limits::max_alloc)");
    }
    Ok(bytes)
}

/// Writes `bytes` to stdout (for an output given as `-`).
pub fn write_stdout(bytes: &[u8]) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(bytes)
        .and_then(|()| out.flush())
        .context("writing stdout")
}

/// Adds "`verb` `path`" to an error unless its message names the path
/// already (the library's errors carry their file), so a path shows once.
pub fn context<T>(result: prim::Result<T>, verb: &str, path: &Path) -> anyhow::Result<T> {
    result.map_err(|e| {
        let shown = path.display().to_string();
        if e.to_string().contains(&shown) {
            anyhow::Error::new(e)
        } else {
            anyhow::Error::new(e).context(format!("{verb} {shown}"))
        }
    })
}

/// A model from a `.prim` / `.prim.json` file, or from stdin for `-` (binary
/// or JSON, told apart by the first byte).
pub fn read_model(path: &Path) -> anyhow::Result<prim::model::Model> {
    if !is_dash(path) {
        return context(prim::io::read_model(path), "reading", path);
    }
    let bytes = read_stdin()?;
    let json = bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{');
    let options = prim::format::ReadOptions::DEFAULT;
    let model = if json {
        prim::format::json::from_slice(&bytes, &options)
    } else {
        prim::format::from_bytes(&bytes, &options)
    };
    model.context("reading stdin")
}

/// The path as given, for messages and JSON (`-` stays `-`).
pub fn shown(path: &Path) -> String {
    path.display().to_string()
}

/// A file's size, or 0 for stdout and unreadable files.
pub fn file_size(path: &Path) -> u64 {
    if is_dash(path) {
        return 0;
    }
    std::fs::metadata(path).map(|m| m.len()).unwrap_or(0)
}

/// `IN` or `-o IN`: the output of a command that takes it either way.
pub fn one_output(flag: Option<PathBuf>, positional: Option<PathBuf>) -> anyhow::Result<PathBuf> {
    match (flag, positional) {
        (Some(p), None) | (None, Some(p)) => Ok(p),
        (Some(_), Some(_)) => anyhow::bail!("give the output once: either -o OUT or a second positional argument"),
        (None, None) => anyhow::bail!("no output: give -o OUT"),
    }
}

/// An error and its causes, each said once: a cause whose text the message
/// already holds (the library's errors print their source) is left out.
pub fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if !text.contains(&part) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&part);
        }
    }
    text
}
