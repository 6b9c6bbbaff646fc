//! Batch import rules: which files a batch takes, where their outputs go,
//! which shard of a cluster job takes each one, when an existing output is
//! kept, and the fidelity gate with its retries at more capacity.
//!
//! These are the parts of `prim import IN... -o OUTDIR` that do not depend on
//! a terminal; the CLI adds the worker threads, the progress bar and the
//! summary file. Every rule here is deterministic, so independent jobs that
//! share nothing but the command line agree on them:
//!
//! - [`discover`] walks files and folders in byte order of their relative
//!   paths; the output of `DIR/sub/a.obj` is `OUTDIR/sub/a.prim`.
//! - [`Shard::takes`] hashes the relative path (FNV-1a, 64 bit, over its
//!   UTF-8 bytes with `/` separators), so `--shard I/N` for I = 0..N covers
//!   every file exactly once on any machine.
//! - [`is_up_to_date`] compares the `source.sha256` and `import.settings`
//!   metadata of an existing output with the source and the requested
//!   settings.
//! - [`import_gated`] imports, measures against the source, and retries with
//!   [`more_capacity`] while a [`Gate`] is missed.

use super::options::{Import, ImportOptions, Stage};
use super::pipeline::import_mesh_with_groups;
use super::report::fidelity;
use crate::error::{Error, Result};
use crate::metrics::{EvalOptions, EvalReport};
use crate::model::{RecordStorage, TriMesh};
use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

/// Metadata key of the requested settings' fingerprint (see [`is_up_to_date`]).
pub const SETTINGS_KEY: &str = "import.settings";
/// Metadata key of the source's SHA-256 (spec §7.2.1).
pub const SOURCE_SHA_KEY: &str = "source.sha256";

/// One file of a batch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BatchItem {
    /// The mesh file as given or found.
    pub source: PathBuf,
    /// Its path relative to the folder it was found in (its file name when
    /// given directly), with `/` separators: what shards hash and summaries name.
    pub relative: String,
    /// Where its `.prim` goes: the output folder joined with `relative`,
    /// extension replaced by `extension`.
    pub output: PathBuf,
}

/// A path a batch could not take, with why (an error row of the summary).
#[derive(Debug)]
pub struct Rejected {
    /// The path as given or found.
    pub source: PathBuf,
    /// Its relative name, as for [`BatchItem::relative`].
    pub relative: String,
    /// Why.
    pub error: Error,
}

/// What [`discover`] found.
#[derive(Debug, Default)]
pub struct Discovery {
    /// Files to import, sorted by [`BatchItem::relative`].
    pub items: Vec<BatchItem>,
    /// Inputs that cannot be imported (missing, unreadable folder, two
    /// inputs with one output), in input order.
    pub rejected: Vec<Rejected>,
}

/// True for a path whose extension names a mesh format `prim` reads.
pub fn is_mesh_path(path: &Path) -> bool {
    crate::io::FileFormat::from_path(path).is_some_and(|f| f.is_mesh())
}

/// Finds the mesh files of `inputs`: a file is taken as it is (whatever its
/// extension: asking for it is asking to import it), a folder is walked
/// recursively for files whose extension is a mesh format's (`.obj`, `.stl`,
/// `.gltf`, `.glb`, any case), without following symbolic links to folders.
/// Outputs go under `out_dir`, mirroring each folder's tree, with the file's
/// extension replaced by `extension` (`"prim"` or `"prim.json"`).
///
/// Two inputs with the same output (`a.obj` and `a.stl`, or one file given
/// twice) keep the first in relative-path order; the others are rejected.
pub fn discover(inputs: &[PathBuf], out_dir: &Path, extension: &str) -> Discovery {
    let mut found: Vec<(PathBuf, String)> = Vec::new();
    let mut rejected = Vec::new();
    for input in inputs {
        let meta = match std::fs::metadata(input) {
            Ok(m) => m,
            Err(e) => {
                rejected.push(Rejected {
                    source: input.clone(),
                    relative: display_relative(input),
                    error: Error::io(Some(input.clone()), e),
                });
                continue;
            }
        };
        if meta.is_dir() {
            walk(input, input, &mut found, &mut rejected);
        } else {
            let name = input
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            found.push((input.clone(), name));
        }
    }
    found.sort_by(|a, b| a.1.cmp(&b.1).then_with(|| a.0.cmp(&b.0)));
    let mut items: Vec<BatchItem> = Vec::new();
    let mut taken: BTreeMap<PathBuf, String> = BTreeMap::new();
    for (source, relative) in found {
        let output = out_dir.join(with_extension(&relative, extension));
        if let Some(first) = taken.get(&output) {
            rejected.push(Rejected {
                error: Error::parameter(
                    "inputs",
                    format!(
                        "{} has the same output {} as {first}",
                        source.display(),
                        output.display()
                    ),
                ),
                source,
                relative,
            });
            continue;
        }
        taken.insert(output.clone(), source.display().to_string());
        items.push(BatchItem {
            source,
            relative,
            output,
        });
    }
    Discovery { items, rejected }
}

fn display_relative(path: &Path) -> String {
    path.components()
        .filter_map(|c| match c {
            Component::Normal(s) => Some(s.to_string_lossy().into_owned()),
            _ => None,
        })
        .collect::<Vec<_>>()
        .join("/")
}

fn walk(root: &Path, dir: &Path, found: &mut Vec<(PathBuf, String)>, rejected: &mut Vec<Rejected>) {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) => {
            rejected.push(Rejected {
                source: dir.to_path_buf(),
                relative: relative_to(root, dir),
                error: Error::io(Some(dir.to_path_buf()), e),
            });
            return;
        }
    };
    let mut paths: Vec<(PathBuf, bool)> = Vec::new();
    for entry in entries {
        match entry.and_then(|e| Ok((e.path(), e.file_type()?))) {
            // `file_type` does not follow symbolic links: a link to a folder
            // is neither walked (no cycles) nor taken as a mesh.
            Ok((path, ty)) if ty.is_dir() => paths.push((path, true)),
            Ok((path, ty)) if ty.is_file() || ty.is_symlink() => paths.push((path, false)),
            Ok(_) => {}
            Err(e) => rejected.push(Rejected {
                source: dir.to_path_buf(),
                relative: relative_to(root, dir),
                error: Error::io(Some(dir.to_path_buf()), e),
            }),
        }
    }
    paths.sort();
    for (path, is_dir) in paths {
        if is_dir {
            walk(root, &path, found, rejected);
        } else if is_mesh_path(&path) && std::fs::metadata(&path).is_ok_and(|m| m.is_file()) {
            let relative = relative_to(root, &path);
            found.push((path, relative));
        }
    }
}

fn relative_to(root: &Path, path: &Path) -> String {
    display_relative(path.strip_prefix(root).unwrap_or(path))
}

/// `a/b.obj` → `a/b.prim` (the last extension replaced; none is added to).
fn with_extension(relative: &str, extension: &str) -> String {
    let (dir, name) = match relative.rsplit_once('/') {
        Some((d, n)) => (Some(d), n),
        None => (None, relative),
    };
    let stem = match name.rsplit_once('.') {
        Some((s, _)) if !s.is_empty() => s,
        _ => name,
    };
    match dir {
        Some(d) => format!("{d}/{stem}.{extension}"),
        None => format!("{stem}.{extension}"),
    }
}

/// Reads a `--list` file: one path per line; blank lines and lines starting
/// with `#` are skipped, a trailing `\r` is dropped. Relative paths are
/// relative to the current directory, as on the command line. The file is
/// read as any input is ([`crate::io::read_input`]: a regular file within
/// `limits.max_alloc`), and must be UTF-8.
pub fn read_list(path: &Path, limits: &crate::limits::Limits) -> Result<Vec<PathBuf>> {
    // Bounded like every input (`max_alloc`, regular files only): a list
    // that is /dev/zero or a sparse terabyte is an error, not a hang.
    let bytes = crate::io::read_input(path, limits)?;
    let text = String::from_utf8(bytes).map_err(|e| {
        Error::format(
            crate::error::Position::byte(e.utf8_error().valid_up_to() as u64),
            None,
            "the list is not UTF-8 text",
        )
        .with_path(path)
    })?;
    Ok(text
        .lines()
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(PathBuf::from)
        .collect())
}

/// `--shard I/N`: share `index` (0-based, below `count`) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which share, 0..count.
    pub index: u64,
    /// How many shares.
    pub count: u64,
}

impl Shard {
    /// Parses `I/N` with 0 ≤ I < N.
    pub fn parse(text: &str) -> Result<Shard> {
        let bad = || Error::parameter("shard", format!("`{text}`: expected I/N with 0 <= I < N, e.g. 0/3"));
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: u64 = i.trim().parse().map_err(|_| bad())?;
        let count: u64 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// True when this shard takes the file of this relative path.
    pub fn takes(&self, relative: &str) -> bool {
        shard_hash(relative) % self.count == self.index
    }
}

/// FNV-1a, 64 bit, of the path's UTF-8 bytes: the same on every platform and
/// in every language (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
pub fn shard_hash(relative: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in relative.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The canonical text of the settings a batch was asked for, one
/// `name=value` line each in the order given: what `import.settings`
/// fingerprints (the CLI stores the first 16 hex digits of its SHA-256).
/// Retries of the gate change the settings a file is imported with, but not
/// this text, so a retried output is up to date for the same command.
pub fn settings_text(opts: &ImportOptions, extra: &[(String, String)]) -> String {
    let mut out = String::new();
    for (k, v) in super::report::settings_metadata(opts).iter().chain(extra) {
        out.push_str(k);
        out.push('=');
        out.push_str(v);
        out.push('\n');
    }
    out
}

/// True when an existing output's metadata records the same source SHA-256
/// and the same settings fingerprint: the batch keeps it (`--force` redoes it).
/// An output without either key is never up to date.
pub fn is_up_to_date(metadata: &BTreeMap<String, String>, source_sha256: &str, settings: &str) -> bool {
    metadata.get(SOURCE_SHA_KEY).map(String::as_str) == Some(source_sha256)
        && metadata.get(SETTINGS_KEY).map(String::as_str) == Some(settings)
}

/// The fidelity gate: the thresholds an import must meet (all that are set).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub struct Gate {
    /// Lowest F1 at the evaluation's first τ. Default: none.
    pub min_f1: Option<f64>,
    /// Highest CD-L2 ×10³. Default: none.
    pub max_cd_l2: Option<f64>,
    /// Lowest volumetric IoU (an evaluation without IoU misses it). Default: none.
    pub min_iou: Option<f64>,
}

impl Gate {
    /// No threshold.
    pub const NONE: Gate = Gate {
        min_f1: None,
        max_cd_l2: None,
        min_iou: None,
    };

    /// A gate with these thresholds; each must be finite and, for F1 and IoU,
    /// in [0, 1], and CD ≥ 0.
    pub fn new(min_f1: Option<f64>, max_cd_l2: Option<f64>, min_iou: Option<f64>) -> Result<Gate> {
        let unit = |name: &'static str, v: Option<f64>| match v {
            Some(x) if !(x.is_finite() && (0.0..=1.0).contains(&x)) => {
                Err(Error::parameter(name, format!("{x} is not in [0, 1]")))
            }
            _ => Ok(()),
        };
        unit("min_f1", min_f1)?;
        unit("min_iou", min_iou)?;
        if let Some(x) = max_cd_l2 {
            if !(x.is_finite() && x >= 0.0) {
                return Err(Error::parameter("max_cd_l2", format!("{x} is not a finite number ≥ 0")));
            }
        }
        Ok(Gate {
            min_f1,
            max_cd_l2,
            min_iou,
        })
    }

    /// True when some threshold is set.
    pub fn is_set(&self) -> bool {
        self.min_f1.is_some() || self.max_cd_l2.is_some() || self.min_iou.is_some()
    }

    /// How far `report` falls short: the sum over set thresholds of the
    /// relative shortfall (0 when all are met). A missing IoU counts as 0.
    pub fn shortfall(&self, report: &EvalReport) -> f64 {
        let mut s = 0.0;
        let f1 = report.f1.first().map_or(0.0, |f| f.f1);
        if let Some(min) = self.min_f1 {
            s += ((min - f1) / min.max(1e-12)).max(0.0);
        }
        if let Some(min) = self.min_iou {
            s += ((min - report.iou.unwrap_or(0.0)) / min.max(1e-12)).max(0.0);
        }
        if let Some(max) = self.max_cd_l2 {
            s += ((report.cd_l2_x1e3 - max) / max.max(1e-12)).max(0.0);
        }
        // NaN figures never meet a gate.
        if s.is_nan() {
            f64::INFINITY
        } else {
            s
        }
    }
}

/// The import options of retry `attempt` (0 is the first try, `opts` as
/// given): each retry adds capacity on the three levers that give the fit
/// more parts to work with. The grid gets 25 % more points per axis (finer
/// detail; at most 256), regions
/// may be smaller (`min_region_divisor` × (1 + attempt/2)), and the
/// post-match prune keeps more (`prune_after_match` halved each time, so
/// fewer near-copies are merged away).
pub fn more_capacity(opts: &ImportOptions, attempt: u32) -> ImportOptions {
    let mut o = opts.clone();
    if attempt == 0 {
        return o;
    }
    let k = attempt as i32;
    let n0 = opts.tsdf.resolution as f64;
    let n = (n0 * 1.25f64.powi(k)).round().min(256.0).max(n0) as usize;
    o.tsdf = o.tsdf.with_resolution(n);
    o.fit.min_region_divisor = (f64::from(opts.fit.min_region_divisor) * (1.0 + f64::from(attempt) / 2.0))
        .round()
        .min(f64::from(u32::MAX)) as u32;
    o.prune_after_match = opts.prune_after_match / 2f64.powi(k);
    o
}

/// What [`import_gated`] kept.
#[derive(Debug)]
pub struct GatedImport {
    /// The import kept: the first that met the gate, or the one that fell
    /// least short ([`Gate::shortfall`]; the earlier on ties).
    pub import: Import,
    /// Its evaluation against the source.
    pub report: EvalReport,
    /// Its `fidelity.*` metadata entries (also set on the model).
    pub fidelity: Vec<(String, String)>,
    /// True when it meets the gate.
    pub met: bool,
    /// Imports run, 1..=max_tries.
    pub tries: u32,
    /// Which try was kept, 1-based.
    pub kept_try: u32,
}

/// Imports `mesh`, evaluates the result against it, and while `gate` is
/// missed retries with [`more_capacity`], up to `max_tries` imports in all
/// (at least 1). The primitives are first brought to the values a file with
/// record storage `storage` holds ([`crate::format::stored_primitives`]), so
/// the figures measure what is stored. The kept model carries `fidelity.*`,
/// and `import.tries` / `import.gate` (`met` or `missed`) when a gate is set.
///
/// Like [`import_mesh`](super::import_mesh), the result depends only on the inputs.
pub fn import_gated(
    mesh: &TriMesh,
    opts: &ImportOptions,
    storage: RecordStorage,
    eval: &EvalOptions,
    gate: &Gate,
    max_tries: u32,
    progress: &(dyn Fn(Stage, usize, usize) + Sync),
) -> Result<GatedImport> {
    import_gated_with_groups(mesh, &[], opts, storage, eval, gate, max_tries, progress)
}

/// [`import_gated`] with the groups of the mesh's file as hints for the
/// split into parts, as [`import_mesh_with_groups`] takes them.
#[allow(clippy::too_many_arguments)]
pub fn import_gated_with_groups(
    mesh: &TriMesh,
    groups: &[crate::io::MeshGroup],
    opts: &ImportOptions,
    storage: RecordStorage,
    eval: &EvalOptions,
    gate: &Gate,
    max_tries: u32,
    progress: &(dyn Fn(Stage, usize, usize) + Sync),
) -> Result<GatedImport> {
    let tries = max_tries.max(1);
    let mut best: Option<(f64, GatedImport)> = None;
    let mut ran = 0;
    for attempt in 0..tries {
        ran = attempt + 1;
        let o = more_capacity(opts, attempt);
        let mut import = import_mesh_with_groups(mesh, groups, &o, progress)?;
        let stored = crate::format::stored_primitives(import.model.primitives(), storage)?;
        let mut model = crate::model::Model::new(stored);
        for (k, v) in import.model.metadata() {
            model.set_metadata(k.clone(), v.clone())?;
        }
        import.model = model;
        let (report, entries) = fidelity(&import.model, mesh, eval)?;
        let shortfall = gate.shortfall(&report);
        let met = shortfall == 0.0;
        let candidate = GatedImport {
            import,
            report,
            fidelity: entries,
            met,
            tries: attempt + 1,
            kept_try: attempt + 1,
        };
        if best.as_ref().is_none_or(|(s, _)| shortfall < *s) {
            best = Some((shortfall, candidate));
        }
        if met || !gate.is_set() {
            break;
        }
    }
    let (_, mut kept) = best.ok_or_else(|| Error::internal("import_gated ran no import"))?;
    kept.tries = ran;
    let model = &mut kept.import.model;
    for (k, v) in &kept.fidelity {
        model.set_metadata(k.clone(), v.clone())?;
    }
    if gate.is_set() {
        model.set_metadata("import.gate", if kept.met { "met" } else { "missed" })?;
        model.set_metadata("import.tries", kept.kept_try.to_string())?;
    }
    Ok(kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_parse_rejects_out_of_range() {
        assert_eq!(Shard::parse("1/3").ok(), Some(Shard { index: 1, count: 3 }));
        for bad in ["3/3", "0/0", "x/2", "1", "-1/2", "1/-2"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn fnv1a_matches_the_published_vectors() {
        // FNV-1a 64 test vectors (Fowler, Noll, Vo: "FNV-1a hash").
        assert_eq!(shard_hash(""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(shard_hash("a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(shard_hash("foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn extension_is_replaced_not_added() {
        assert_eq!(with_extension("a/b.obj", "prim"), "a/b.prim");
        assert_eq!(with_extension("b.tar.stl", "prim"), "b.tar.prim");
        assert_eq!(with_extension(".obj", "prim"), ".obj.prim");
        assert_eq!(with_extension("noext", "prim.json"), "noext.prim.json");
    }

    #[test]
    fn more_capacity_grows_each_lever() {
        let o = ImportOptions::DEFAULT;
        assert_eq!(more_capacity(&o, 0), o);
        let r = more_capacity(&o, 1);
        assert!(r.tsdf.resolution > o.tsdf.resolution);
        assert!(r.fit.min_region_divisor > o.fit.min_region_divisor);
        assert!(r.prune_after_match < o.prune_after_match);
        assert!(more_capacity(&o, 20).tsdf.resolution <= 256);
    }
}
