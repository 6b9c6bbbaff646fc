//! spec §11: the `.prim.json` text form, a lossless 1:1 image of the binary.
//!
//! ```json
//! {
//!   "format": "prim",
//!   "version": "1.0",
//!   "records": "plain",
//!   "metadata": {
//!     "units": "m"
//!   },
//!   "primitives": [
//!     {"type": "cuboid", "size": [1.0, 2.0, 0.5], "eps": [0.1, 0.1], "translation": [0.0, 0.0, 0.0], "rotation": [0.0, 0.0, 0.0], "name": "seat"}
//!   ]
//! }
//! ```
//!
//! Numbers are written as the shortest decimal that reads back as the same
//! f32 and are read with correct rounding, so binary → JSON → binary is
//! byte-identical. `metadata` and `name` are omitted when empty;
//! `"subtract": true` marks a negative primitive (§7.5) and is omitted for
//! positive ones, and the version is the lowest that expresses the model.

use super::header::{check_version, minor_for, MINOR_SUBTRACTION};
use super::{read_bounded, ReadOptions};
use crate::error::{Error, Position, Report, Result};
use crate::limits::Limits;
use crate::model::{metadata_entry_problem, name_problem, Model, PrimType, RawPrimitive, RecordStorage};
use serde::de::{Deserializer, MapAccess, Visitor};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{Read, Write};

/// §11: the value of the `format` member.
pub const FORMAT_NAME: &str = "prim";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Doc {
    format: String,
    version: String,
    records: String,
    #[serde(default, deserialize_with = "unique_map")]
    metadata: BTreeMap<String, String>,
    primitives: Vec<Prim>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Prim {
    #[serde(rename = "type")]
    kind: String,
    size: [f32; 3],
    eps: [f32; 2],
    translation: [f32; 3],
    rotation: [f32; 3],
    #[serde(default)]
    name: Option<String>,
    // spec §11, §7.5: absent or false = positive.
    #[serde(default)]
    subtract: bool,
}

/// A JSON object as a map, refusing repeated keys (§11: keys are unique).
fn unique_map<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<BTreeMap<String, String>, D::Error> {
    struct V;
    impl<'de> Visitor<'de> for V {
        type Value = BTreeMap<String, String>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object of string values")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> std::result::Result<Self::Value, A::Error> {
            let mut m = BTreeMap::new();
            while let Some((k, v)) = a.next_entry::<String, String>()? {
                if m.contains_key(&k) {
                    return Err(serde::de::Error::custom(format!("metadata key {k:?} appears twice")));
                }
                m.insert(k, v);
            }
            Ok(m)
        }
    }
    d.deserialize_map(V)
}

fn num(out: &mut String, v: &[f32]) {
    out.push('[');
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        // serde_json writes f32 with ryu: the shortest decimal that reads back as `x`.
        out.push_str(&serde_json::to_string(x).unwrap_or_else(|_| "null".into()));
    }
    out.push(']');
}

fn string(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

/// The JSON text of `model` (§11), one primitive per line, ending in a newline.
pub fn to_string(model: &Model) -> String {
    let mut o = String::new();
    o.push_str("{\n");
    let _ = writeln!(o, "  \"format\": \"{FORMAT_NAME}\",");
    let _ = writeln!(o, "  \"version\": \"{}.{}\",", super::VERSION_MAJOR, minor_for(model));
    let _ = writeln!(o, "  \"records\": \"{}\",", model.storage().name());
    if !model.metadata().is_empty() {
        o.push_str("  \"metadata\": {\n");
        let n = model.metadata().len();
        for (i, (k, v)) in model.metadata().iter().enumerate() {
            let comma = if i + 1 < n { "," } else { "" };
            let _ = writeln!(o, "    {}: {}{comma}", string(k), string(v));
        }
        o.push_str("  },\n");
    }
    o.push_str("  \"primitives\": [");
    let n = model.len();
    for (i, p) in model.primitives().iter().enumerate() {
        o.push_str(if i == 0 { "\n" } else { ",\n" });
        let _ = write!(o, "    {{\"type\": {}, \"size\": ", string(p.kind().name()));
        num(&mut o, &p.size());
        o.push_str(", \"eps\": ");
        num(&mut o, &p.eps());
        o.push_str(", \"translation\": ");
        num(&mut o, &p.translation());
        o.push_str(", \"rotation\": ");
        num(&mut o, &p.rotation());
        if let Some(name) = model.name(i) {
            let _ = write!(o, ", \"name\": {}", string(name));
        }
        if model.is_negative(i) {
            o.push_str(", \"subtract\": true");
        }
        o.push('}');
    }
    o.push_str(if n == 0 { "]\n" } else { "\n  ]\n" });
    o.push_str("}\n");
    o
}

/// Writes the JSON text of `model` (§11).
pub fn to_writer(mut writer: impl Write, model: &Model) -> Result<()> {
    writer.write_all(to_string(model).as_bytes())?;
    Ok(())
}

/// Reads a `.prim.json` document from a reader (at most `max_alloc` bytes).
pub fn from_reader(mut reader: impl Read, opts: &ReadOptions) -> Result<Model> {
    let bytes = read_bounded(&mut reader, &opts.limits)?;
    from_slice(&bytes, opts)
}

/// Reads a `.prim.json` document. Syntax errors give [`crate::ErrorKind::Format`]
/// at their line (§11); broken value rules are collected into one
/// [`crate::ErrorKind::Validation`] report, each at its record.
pub fn from_slice(bytes: &[u8], opts: &ReadOptions) -> Result<Model> {
    let doc: Doc = serde_json::from_slice(bytes)
        .map_err(|e| Error::format(Position::line(e.line() as u64), Some("§11"), format!("{e}")))?;
    if doc.format != FORMAT_NAME {
        return Err(Error::format(
            Position::default(),
            Some("§11"),
            format!("\"format\" is {:?}, expected \"{FORMAT_NAME}\"", doc.format),
        ));
    }
    let version = doc
        .version
        .split_once('.')
        .and_then(|(a, b)| Some((a.parse::<u16>().ok()?, b.parse::<u16>().ok()?)));
    let Some((major, minor)) = version else {
        return Err(Error::format(
            Position::default(),
            Some("§11"),
            format!("\"version\" is {:?}, expected \"major.minor\"", doc.version),
        ));
    };
    check_version(major, minor, Position::default())?;
    let Some(storage) = RecordStorage::from_name(&doc.records) else {
        return Err(Error::format(
            Position::default(),
            Some("§11"),
            format!(
                "\"records\" is {:?}, expected \"plain\", \"deflate\", \"f16\" or \"quantized\"",
                doc.records
            ),
        ));
    };
    if storage == RecordStorage::Quantized && minor < super::QUANTIZED_MINOR {
        return Err(Error::format(
            Position::default(),
            Some("§8.25"),
            format!("\"records\": \"quantized\" needs version 1.1 or later, the file says {major}.{minor}"),
        ));
    }
    Limits::check(
        Position::default(),
        "primitive count (spec §8.6)",
        doc.primitives.len() as u64,
        opts.limits.max_primitives,
    )?;
    let mut report = Report::capped(opts.limits.max_findings);
    for (k, v) in &doc.metadata {
        if let Some((section, msg)) = metadata_entry_problem(k, v) {
            report.push(Position::default(), section, msg);
        }
    }
    if doc.metadata.len() > crate::model::MAX_METADATA_ENTRIES {
        report.push(
            Position::default(),
            "§8.16",
            format!("{} metadata entries exceed the limit (§10)", doc.metadata.len()),
        );
    }
    let mut primitives = Vec::new();
    let mut names = Vec::new();
    let mut negative = Vec::new();
    for (i, p) in doc.primitives.iter().enumerate() {
        let at = Position::record(i as u64, None);
        if p.subtract && minor < MINOR_SUBTRACTION {
            report.push(
                at.clone(),
                "§8.20",
                format!("\"subtract\" needs version 1.{MINOR_SUBTRACTION}, the document says {major}.{minor}"),
            );
        }
        negative.push(p.subtract);
        let name = p.name.clone().filter(|n| !n.is_empty());
        if let Some(msg) = name.as_deref().and_then(name_problem) {
            report.push(at.clone(), "§8.17", msg);
        }
        names.push(name);
        let Some(kind) = PrimType::from_name(&p.kind) else {
            report.push(at, "§8.14", format!("unknown type {:?}", p.kind));
            continue;
        };
        let raw = RawPrimitive {
            type_code: kind.code(),
            size: p.size,
            eps: p.eps,
            translation: p.translation,
            rotation: p.rotation,
        };
        let findings = raw.findings();
        if findings.is_empty() {
            primitives.push(raw.validate()?);
        }
        for f in findings {
            report.push(at.clone(), f.section, f.message);
        }
    }
    if !report.is_empty() {
        return Err(report.into());
    }
    Model::from_parts(primitives, names, doc.metadata, storage)?.with_negatives(negative)
}
