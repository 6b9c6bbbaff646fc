//! A whole `.prim` document: the primitives, their optional names, the
//! metadata key/values, and how the records are stored (spec §2–§7).
//!
//! A [`Model`] is valid by construction: every primitive passed spec
//! §8.10–§8.14, every name and metadata entry passed §8.16–§8.18, so any
//! `Model` can be written without error.

use super::primitive::{PrimType, Primitive};
use crate::error::{Error, Result};
use std::collections::BTreeMap;

/// Longest per-primitive name, in UTF-8 bytes (spec §7.3, §10).
pub const MAX_NAME_BYTES: usize = 255;
/// Longest metadata key, in bytes (spec §7.2, §10).
pub const MAX_KEY_BYTES: usize = 255;
/// Longest metadata value, in UTF-8 bytes (spec §7.2, §10).
pub const MAX_VALUE_BYTES: usize = 65_535;
/// Most metadata entries in one file (spec §7.2, §10).
pub const MAX_METADATA_ENTRIES: usize = 4096;

/// Well-known metadata key (spec §7.2.1): length unit of every size and
/// translation, for example `m` or `mm`.
pub const META_UNITS: &str = "units";
/// Well-known metadata key (spec §7.2.1): the source mesh's file name.
pub const META_SOURCE_FILE: &str = "source.file";
/// Well-known metadata key (spec §7.2.1): SHA-256 of the source mesh file,
/// 64 lower-case hexadecimal digits (rule §8.18).
pub const META_SOURCE_SHA256: &str = "source.sha256";
/// Well-known metadata key prefix (spec §7.2.1): fit settings, for example
/// `fit.grid = 100`.
pub const META_FIT_PREFIX: &str = "fit.";
/// Well-known metadata key prefix (spec §7.2.1): measured fidelity figures,
/// each a decimal number (rule §8.18), for example `fidelity.iou = 0.93`.
pub const META_FIDELITY_PREFIX: &str = "fidelity.";

/// Whether a key has the syntax of spec §7.2 / rule §8.16: 1–255 bytes of
/// ASCII letters, digits, `.`, `_` and `-`.
pub fn is_valid_metadata_key(key: &str) -> bool {
    !key.is_empty()
        && key.len() <= MAX_KEY_BYTES
        && key
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'.' || b == b'_' || b == b'-')
}

/// The rule a metadata entry breaks, if any, as (spec §, message): key syntax
/// and value length (§8.16), well-known value syntax (§8.18).
pub fn metadata_entry_problem(key: &str, value: &str) -> Option<(&'static str, String)> {
    if !is_valid_metadata_key(key) {
        return Some((
            "§8.16",
            format!("metadata key {key:?} is not 1–{MAX_KEY_BYTES} bytes of [A-Za-z0-9._-]"),
        ));
    }
    if value.len() > MAX_VALUE_BYTES {
        return Some((
            "§8.16",
            format!(
                "metadata value of {key:?} has {} bytes, more than {MAX_VALUE_BYTES}",
                value.len()
            ),
        ));
    }
    if key == META_SOURCE_SHA256
        && !(value.len() == 64 && value.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f')))
    {
        return Some((
            "§8.18",
            format!("`{META_SOURCE_SHA256}` must be 64 lower-case hex digits, found {value:?}"),
        ));
    }
    if key.starts_with(META_FIDELITY_PREFIX) && !is_decimal_number(value) {
        return Some((
            "§8.18",
            format!("`{key}` must be a finite decimal number, found {value:?}"),
        ));
    }
    None
}

/// A finite decimal number in JSON number syntax (spec §7.2.1).
fn is_decimal_number(s: &str) -> bool {
    // JSON's number grammar: -?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?
    let b = s.as_bytes();
    let mut i = 0;
    let digits = |i: &mut usize| {
        let start = *i;
        while *i < b.len() && b[*i].is_ascii_digit() {
            *i += 1;
        }
        *i - start
    };
    if b.get(i) == Some(&b'-') {
        i += 1;
    }
    match b.get(i) {
        Some(b'0') => i += 1,
        Some(b'1'..=b'9') => {
            digits(&mut i);
        }
        _ => return false,
    }
    if b.get(i) == Some(&b'.') {
        i += 1;
        if digits(&mut i) == 0 {
            return false;
        }
    }
    if matches!(b.get(i), Some(b'e' | b'E')) {
        i += 1;
        if matches!(b.get(i), Some(b'+' | b'-')) {
            i += 1;
        }
        if digits(&mut i) == 0 {
            return false;
        }
    }
    i == b.len() && s.parse::<f64>().map(f64::is_finite).unwrap_or(false)
}

/// The rule a per-primitive name breaks, if any (rule §8.17): at most
/// [`MAX_NAME_BYTES`] bytes.
pub fn name_problem(name: &str) -> Option<String> {
    (name.len() > MAX_NAME_BYTES).then(|| format!("name has {} bytes, more than {MAX_NAME_BYTES}", name.len()))
}

/// How a file stores its primitive records (spec §3.2, §7.1, §7.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[non_exhaustive]
pub enum RecordStorage {
    /// `RECS`: 45-byte f32 records (§4).
    #[default]
    Plain,
    /// `RECZ`: the same records, deflate-compressed (§7.1).
    Deflate,
    /// `RECH`: 23-byte records of IEEE 754 binary16 values, the archival
    /// profile (§7.4). Writing rounds every value to the nearest binary16.
    Half,
    /// `RECQ`: records quantized on a grid spanning the model and
    /// entropy-coded, the compact archival profile (spec §7.6).
    Quantized,
}

impl RecordStorage {
    /// All storages, in the order of their JSON names.
    pub const ALL: [RecordStorage; 4] = [
        RecordStorage::Plain,
        RecordStorage::Deflate,
        RecordStorage::Half,
        RecordStorage::Quantized,
    ];
    /// The name used in the JSON form (§11) and reports: `plain`, `deflate`, `f16`.
    pub fn name(self) -> &'static str {
        match self {
            RecordStorage::Plain => "plain",
            RecordStorage::Deflate => "deflate",
            RecordStorage::Half => "f16",
            RecordStorage::Quantized => "quantized",
        }
    }
    /// The storage whose [`RecordStorage::name`] is `name`.
    pub fn from_name(name: &str) -> Option<RecordStorage> {
        RecordStorage::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// A `.prim` document: primitives in file order, an optional name per
/// primitive, metadata key/values in canonical (byte-wise ascending key)
/// order, and the storage choice the file was read with or will be written
/// with (spec §7.1), so that binary → JSON → binary is byte-identical.
///
/// # Example
/// ```
/// use prim::model::{Model, PrimType, Primitive};
/// # fn main() -> Result<(), prim::Error> {
/// let ball = Primitive::new(PrimType::Superellipsoid, [1.0; 3], [1.0, 1.0], [0.0; 3], [0.0; 3])?;
/// let mut model = Model::new(vec![ball]);
/// model.set_name(0, "ball")?;
/// model.set_metadata("units", "m")?;
/// assert_eq!(model.name(0), Some("ball"));
/// assert_eq!(model.get_metadata("units"), Some("m"));
/// # Ok(())
/// # }
/// ```
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Model {
    primitives: Vec<Primitive>,
    // Same length as `primitives`; `None` = no name (stored as an empty name, §7.3).
    names: Vec<Option<String>>,
    // Same length as `primitives`; `true` = subtracted (spec §7.5).
    negative: Vec<bool>,
    metadata: BTreeMap<String, String>,
    storage: RecordStorage,
}

impl Model {
    /// A model of these primitives, with no names, no metadata, stored
    /// plain ([`RecordStorage::Plain`]).
    pub fn new(primitives: Vec<Primitive>) -> Model {
        let names = vec![None; primitives.len()];
        let negative = vec![false; primitives.len()];
        Model {
            primitives,
            names,
            negative,
            metadata: BTreeMap::new(),
            storage: RecordStorage::Plain,
        }
    }
    /// The primitives, in file order.
    pub fn primitives(&self) -> &[Primitive] {
        &self.primitives
    }
    /// Number of primitives.
    pub fn len(&self) -> usize {
        self.primitives.len()
    }
    /// True when the model has no primitive.
    pub fn is_empty(&self) -> bool {
        self.primitives.is_empty()
    }
    /// Appends a positive primitive without a name.
    pub fn push(&mut self, primitive: Primitive) {
        self.primitives.push(primitive);
        self.names.push(None);
        self.negative.push(false);
    }
    /// Appends a negative (subtracted) primitive without a name (spec §7.5).
    pub fn push_negative(&mut self, primitive: Primitive) {
        self.push(primitive);
        if let Some(last) = self.negative.last_mut() {
            *last = true;
        }
    }
    /// Whether primitive `index` is subtracted from the solid (spec §7.5);
    /// `false` out of range.
    pub fn is_negative(&self, index: usize) -> bool {
        self.negative.get(index).copied().unwrap_or(false)
    }
    /// Marks primitive `index` as subtracted (`true`) or added (spec §7.5).
    /// Fails with [`crate::ErrorKind::Parameter`] when `index` is out of range.
    pub fn set_negative(&mut self, index: usize, negative: bool) -> Result<()> {
        *per_primitive(&mut self.negative, index)? = negative;
        Ok(())
    }
    /// True when at least one primitive is subtracted (then a writer emits
    /// the `SUBT` chunk and version 1.1, spec §7.5, §9.1).
    pub fn has_negatives(&self) -> bool {
        self.negative.iter().any(|&n| n)
    }
    /// Whether each primitive is subtracted, in primitive order.
    pub fn negatives(&self) -> impl ExactSizeIterator<Item = bool> + '_ {
        self.negative.iter().copied()
    }
    /// The roles as a slice, `None` when no primitive is subtracted.
    pub(crate) fn negative_slice(&self) -> Option<&[bool]> {
        self.has_negatives().then_some(self.negative.as_slice())
    }
    /// Sets every primitive's role at once (the readers' `SUBT` chunk).
    pub(crate) fn with_negatives(mut self, negative: Vec<bool>) -> Result<Model> {
        if negative.len() != self.primitives.len() {
            return Err(Error::internal("roles and primitives differ in length"));
        }
        self.negative = negative;
        Ok(self)
    }
    /// The name of primitive `index`, if it has one (spec §7.3).
    pub fn name(&self, index: usize) -> Option<&str> {
        self.names.get(index).and_then(|n| n.as_deref())
    }
    /// Names primitive `index` (spec §7.3); an empty name removes the name.
    /// Fails with [`crate::ErrorKind::Parameter`] when `index` is out of
    /// range or the name is longer than [`MAX_NAME_BYTES`].
    pub fn set_name(&mut self, index: usize, name: impl Into<String>) -> Result<()> {
        let name = name.into();
        if let Some(why) = name_problem(&name) {
            return Err(Error::parameter("name", why));
        }
        *per_primitive(&mut self.names, index)? = (!name.is_empty()).then_some(name);
        Ok(())
    }
    /// True when at least one primitive has a name (then a writer emits the
    /// `NAME` chunk, spec §7.3).
    pub fn has_names(&self) -> bool {
        self.names.iter().any(Option::is_some)
    }
    /// The metadata, in canonical order: keys ascending byte-wise (spec §7.2).
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }
    /// The value of metadata `key`.
    pub fn get_metadata(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }
    /// Sets metadata `key` to `value`, replacing any earlier value. Fails
    /// with [`crate::ErrorKind::Parameter`] when the entry breaks rule §8.16
    /// or §8.18, or the model already has [`MAX_METADATA_ENTRIES`] keys.
    pub fn set_metadata(&mut self, key: impl Into<String>, value: impl Into<String>) -> Result<()> {
        let (key, value) = (key.into(), value.into());
        if let Some((section, why)) = metadata_entry_problem(&key, &value) {
            return Err(Error::parameter("metadata", format!("{why} (spec {section})")));
        }
        if self.metadata.len() >= MAX_METADATA_ENTRIES && !self.metadata.contains_key(&key) {
            return Err(Error::parameter(
                "metadata",
                format!("more than {MAX_METADATA_ENTRIES} entries (spec §10)"),
            ));
        }
        self.metadata.insert(key, value);
        Ok(())
    }
    /// Removes metadata `key`, returning its value.
    pub fn remove_metadata(&mut self, key: &str) -> Option<String> {
        self.metadata.remove(key)
    }
    /// How the records were read, or are to be written: plain (`RECS`),
    /// deflate-compressed (`RECZ`, spec §7.1) or half precision (`RECH`, §7.4).
    pub fn storage(&self) -> RecordStorage {
        self.storage
    }
    /// Chooses the record storage.
    pub fn set_storage(&mut self, storage: RecordStorage) {
        self.storage = storage;
    }
    /// Number of primitives of each type, indexed by type code (spec §4.2).
    pub fn count_by_type(&self) -> [usize; 10] {
        let mut counts = [0; 10];
        for p in &self.primitives {
            counts[p.kind().code() as usize] += 1;
        }
        counts
    }
    /// The world-space axis-aligned bounding box `(min, max)` of all
    /// primitives, each bounded by [`Primitive::world_aabb`]; `None` for an
    /// empty model.
    pub fn bounding_box(&self) -> Option<([f64; 3], [f64; 3])> {
        let mut boxes = self.primitives.iter().map(Primitive::world_aabb);
        let first = boxes.next()?;
        Some(boxes.fold(first, |(lo, hi), (l, h)| {
            (
                [lo[0].min(l[0]), lo[1].min(l[1]), lo[2].min(l[2])],
                [hi[0].max(h[0]), hi[1].max(h[1]), hi[2].max(h[2])],
            )
        }))
    }
    /// Builds a model from decoded parts (used by the readers, which have
    /// checked every rule already).
    pub(crate) fn from_parts(
        primitives: Vec<Primitive>,
        names: Vec<Option<String>>,
        metadata: BTreeMap<String, String>,
        storage: RecordStorage,
    ) -> Result<Model> {
        if names.len() != primitives.len() {
            return Err(Error::internal("names and primitives differ in length"));
        }
        let negative = vec![false; primitives.len()];
        Ok(Model {
            primitives,
            names,
            negative,
            metadata,
            storage,
        })
    }
    /// All names in primitive order (`None` = unnamed).
    pub fn names(&self) -> impl ExactSizeIterator<Item = Option<&str>> + '_ {
        self.names.iter().map(|n| n.as_deref())
    }
}

impl Primitive {
    /// A conservative world-space axis-aligned bounding box `(min, max)`
    /// (spec §5.5): the world box of the rotated local box
    /// `[−a, a]×[−b, b]×[−c, c]`, which contains every type's solid because
    /// every gauge satisfies g ≥ max(|u|, |v|, |w|). Exact for cuboids and for
    /// any primitive whose rotation maps axes to axes.
    pub fn world_aabb(&self) -> ([f64; 3], [f64; 3]) {
        let pose = self.pose();
        let s = self.size().map(f64::from);
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for i in 0..3 {
            // Half-extent along world axis i: Σ_j |R_ij|·s_j.
            let e: f64 = (0..3).map(|j| pose.r[i][j].abs() * s[j]).sum();
            lo[i] = pose.t[i] - e;
            hi[i] = pose.t[i] + e;
        }
        (lo, hi)
    }
}

/// The entry of primitive `index` in a per-primitive vector, or a
/// [`crate::ErrorKind::Parameter`] error naming the model's size.
fn per_primitive<T>(v: &mut [T], index: usize) -> Result<&mut T> {
    let n = v.len();
    v.get_mut(index)
        .ok_or_else(|| Error::parameter("index", format!("primitive {index} does not exist (model has {n})")))
}

/// The type names in code order, handy for per-type reports.
pub fn type_names() -> [&'static str; 10] {
    PrimType::ALL.map(PrimType::name)
}
