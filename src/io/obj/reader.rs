//! Wavefront OBJ reading through `tobj`, behind a pre-scan that gives every
//! error a line number.
//!
//! # What is accepted
//! - Every object (`o`) and group (`g`) is kept, each run of faces after an
//!   `o` or `g` line as one [`MeshGroup`](crate::io::MeshGroup) named by that
//!   line (`tobj` treats the two alike; faces before any such line, or after
//!   one with no name, make an unnamed group); polygons are fan-triangulated
//!   by `tobj`; negative (relative) indices are resolved against the vertices
//!   defined so far, positive ones against all vertices of the file.
//! - `v x y z`, `v x y z w` (divided by w, which must not be 0) and
//!   `v x y z r g b` (colours ignored; on every `v` line or on none, as tobj
//!   needs); `vt` with at least 2 numbers, `vn` with 3.
//! - Faces with fewer than three corners (and `l`, `p` elements) are skipped
//!   with a warning. Materials (`mtllib`) are not loaded. Line continuations
//!   (`\` at the end of a line) are not supported.
//!
//! # Why a pre-scan
//! `tobj` reports errors without a line and can index out of range on faces
//! that point past the vertex list. The pre-scan checks, with line numbers,
//! every number it will parse, every index (`v`, `vt`, `vn`) and the counts
//! against [`crate::Limits`]; only a file that passes is handed to `tobj`.

use std::io::Cursor;

use crate::error::{Error, Position, Result};
use crate::io::read::{check_counts, finish, MeshRead, MeshReadOptions, Soup};
use crate::io::FileFormat;

/// Reads an OBJ file from memory and flattens every object and group into
/// one mesh, keeping each as a group.
pub fn read_obj(bytes: &[u8], options: &MeshReadOptions) -> Result<MeshRead> {
    let mut soup = Soup::new(&options.limits, bytes.len())?;
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(Error::format(Position::byte(0), None, "the OBJ file is empty"));
    }
    let scan = prescan(bytes, options, &mut soup)?;
    let (triangles, vertices, lines) = (scan.triangles, scan.vertices, scan.lines);
    // tobj's own tables come out of the read's one budget before it runs.
    soup.budget.reserve(
        Position::line(scan.lines),
        "read memory (OBJ parser tables, estimated)",
        scan.tobj_bytes(),
        1,
    )?;
    if triangles == 0 {
        return Err(Error::format(
            Position::line(lines),
            None,
            format!("the OBJ file ends at line {lines} with {vertices} vertices but no face of three or more"),
        ));
    }
    let load = tobj::LoadOptions {
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let mut cursor = Cursor::new(bytes);
    // The pre-scan has checked every index tobj will use; catch_unwind is a
    // last line of defence so a tobj bug cannot take the caller down.
    let loaded = std::panic::catch_unwind(move || {
        tobj::load_obj_buf(&mut cursor, &load, |_| Err(tobj::LoadError::OpenFileFailed))
    })
    .map_err(|_| Error::internal("tobj panicked on an OBJ file that passed the pre-scan"))?;
    let (models, _materials) = loaded.map_err(|e| Error::format(Position::default(), None, format!("tobj: {e}")))?;
    for model in &models {
        let m = &model.mesh;
        let start = soup.triangles.len();
        let base = soup.positions.len() as u64;
        let nv = (m.positions.len() / 3) as u64;
        check_counts(
            &options.limits,
            &Position::default(),
            base + nv,
            soup.triangles.len() as u64 + (m.indices.len() / 3) as u64,
        )?;
        soup.reserve_mesh(&Position::default(), nv, (m.indices.len() / 3) as u64)?;
        soup.positions
            .extend(m.positions.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        for t in m.indices.chunks_exact(3) {
            if t.iter().any(|&i| i as u64 >= nv) {
                return Err(Error::internal(format!(
                    "tobj produced index {t:?} past the {nv} vertices of object {:?}",
                    model.name
                )));
            }
            soup.triangles
                .push([t[0], t[1], t[2]].map(|i| (base + i as u64) as u32));
        }
        // tobj's name for faces outside any named `o` / `g`.
        let name = Some(model.name.as_str()).filter(|n| *n != "unnamed_object");
        soup.close_group(&Position::default(), start, name)?;
    }
    finish(soup, FileFormat::Obj, options)
}

/// What the pre-scan counted.
struct Scan {
    triangles: u64,
    vertices: u64,
    lines: u64,
    texcoords: u64,
    normals: u64,
    faces: u64,
    corners: u64,
}

impl Scan {
    /// An upper estimate of what `tobj` 4 allocates for these counts (read
    /// from its source, not measured by it): every vertex, texture and normal
    /// line as f32s, a 24-byte index triple per face corner and a 56-byte
    /// face, one hash entry and output vertex (≈ 80 bytes) per distinct
    /// corner (at most the corners, taken as at most twice the vertices),
    /// and three u32 index arrays per triangle.
    fn tobj_bytes(&self) -> u64 {
        let distinct = self.corners.min(self.vertices.saturating_mul(2));
        [
            self.vertices.saturating_mul(12),
            self.texcoords.saturating_mul(8),
            self.normals.saturating_mul(12),
            self.corners.saturating_mul(24),
            self.faces.saturating_mul(56),
            distinct.saturating_mul(80),
            self.triangles.saturating_mul(36),
        ]
        .iter()
        .fold(0u64, |a, &b| a.saturating_add(b))
    }
}

/// Checks the file line by line and counts what it holds.
fn prescan(bytes: &[u8], options: &MeshReadOptions, soup: &mut Soup) -> Result<Scan> {
    let mut lines = 0u64;
    let (mut nv, mut nvt, mut nvn) = (0u64, 0u64, 0u64);
    let mut triangles = 0u64;
    // The largest positive `v`/`vt`/`vn` index and its line: forward
    // references are legal, so they are checked once all vertices are known.
    let mut max_pos: [(u64, u64); 3] = [(0, 0); 3];
    let mut short_faces = 0u64;
    let (mut faces, mut all_corners) = (0u64, 0u64);
    let mut first_coloured: Option<bool> = None;
    let mut first_short = 0u64;
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line_no = i as u64 + 1;
        lines = line_no;
        let at = || Position::line(line_no);
        let line = std::str::from_utf8(raw).map_err(|e| {
            Error::format(
                at(),
                None,
                format!("not UTF-8 text (byte {} of the line)", e.valid_up_to()),
            )
        })?;
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        match key {
            "v" => {
                let nums: Vec<&str> = words.collect();
                let parse = |w: &str| -> Result<f64> {
                    w.parse::<f64>()
                        .map_err(|_| Error::format(at(), None, format!("`{w}` is not a number")))
                };
                // tobj's rule: x y z, then nothing, a w that divides them, or r g b.
                let w = match nums.len() {
                    3 | 6 => 1.0,
                    4 => parse(nums[3])?,
                    k => {
                        return Err(Error::format(
                            at(),
                            None,
                            format!("`v` with {k} numbers (3, 4 = x y z w, or 6 = x y z r g b are read)"),
                        ))
                    }
                };
                if w == 0.0 {
                    return Err(Error::format(at(), None, "`v` with weight w = 0"));
                }
                // tobj indexes colours by vertex: either every `v` has r g b or none.
                let coloured = nums.len() == 6;
                match first_coloured {
                    None => first_coloured = Some(coloured),
                    Some(c) if c != coloured => {
                        return Err(Error::format(
                            at(),
                            None,
                            "vertex colours on some `v` lines only (all or none are read)",
                        ))
                    }
                    _ => {}
                }
                for (k, t) in nums[..3].iter().enumerate() {
                    let c = (parse(t)? / w) as f32;
                    if !c.is_finite() {
                        return Err(Error::format(
                            at(),
                            None,
                            format!("vertex {} has a non-finite coordinate `{t}` (axis {k})", nv + 1),
                        ));
                    }
                }
                nv += 1;
                check_counts(&options.limits, &at(), nv, triangles)?;
            }
            "vt" | "vn" => {
                // tobj needs 2 numbers for `vt` and 3 for `vn`.
                let need = if key == "vt" { 2 } else { 3 };
                for k in 0..need {
                    let ok = words.next().is_some_and(|w| w.parse::<f64>().is_ok());
                    if !ok {
                        return Err(Error::format(
                            at(),
                            None,
                            format!("`{key}` needs {need} numbers; number {} is missing or bad", k + 1),
                        ));
                    }
                }
                if key == "vt" {
                    nvt += 1;
                } else {
                    nvn += 1;
                }
            }
            "f" => {
                let mut corners = 0u64;
                for w in words {
                    corners += 1;
                    let mut parts = w.split('/');
                    for (slot, count) in [nv, nvt, nvn].into_iter().enumerate() {
                        let part = parts.next().unwrap_or("");
                        if part.is_empty() {
                            if slot == 0 {
                                return Err(Error::format(
                                    at(),
                                    None,
                                    format!("face corner `{w}` has no vertex index"),
                                ));
                            }
                            continue;
                        }
                        let idx: i64 = part
                            .parse()
                            .map_err(|_| Error::format(at(), None, format!("`{part}` in `{w}` is not an index")))?;
                        let kind = ["vertex", "texture", "normal"][slot];
                        if idx == 0 {
                            return Err(Error::format(
                                at(),
                                None,
                                format!("{kind} index 0 (OBJ indices start at 1)"),
                            ));
                        }
                        if idx < 0 {
                            if idx.unsigned_abs() > count {
                                return Err(Error::format(
                                    at(),
                                    None,
                                    format!("relative {kind} index {idx} reaches before the first of {count} defined so far"),
                                ));
                            }
                        } else if idx as u64 > max_pos[slot].0 {
                            max_pos[slot] = (idx as u64, line_no);
                        }
                    }
                }
                faces += 1;
                all_corners += corners;
                if corners < 3 {
                    short_faces += 1;
                    if short_faces == 1 {
                        first_short = line_no;
                    }
                } else {
                    triangles += corners - 2;
                    check_counts(&options.limits, &at(), nv, triangles)?;
                }
            }
            _ => {}
        }
    }
    for (slot, count) in [nv, nvt, nvn].into_iter().enumerate() {
        let (idx, line) = max_pos[slot];
        if idx > count {
            let kind = ["vertex", "texture", "normal"][slot];
            return Err(Error::format(
                Position::line(line),
                None,
                format!("{kind} index {idx} is past the {count} {kind} entries of the file"),
            ));
        }
    }
    if short_faces > 0 {
        soup.warn(
            Position::line(first_short),
            format!("skipped {short_faces} face(s) with fewer than 3 vertices"),
        );
    }
    Ok(Scan {
        triangles,
        vertices: nv,
        lines,
        texcoords: nvt,
        normals: nvn,
        faces,
        corners: all_corners,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::MeshGroup;

    fn groups(text: &str) -> Vec<(Option<String>, std::ops::Range<usize>)> {
        let read = read_obj(text.as_bytes(), &MeshReadOptions::DEFAULT).unwrap();
        read.groups
            .into_iter()
            .map(|MeshGroup { name, triangles }| (name, triangles))
            .collect()
    }

    #[test]
    fn objects_and_groups_are_triangle_ranges() {
        let v = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
        // Faces before any `o`, an `o` with a quad (2 triangles), a `g`
        // with none (no group), a `g` with two triangles, and an `o` with
        // no name.
        let text = format!("{v}f 1 2 3\no body\nf 1 2 3 4\ng empty\ng lid part\nf 1 2 3\nf -4 -2 -1\no\nf 1 3 4\n");
        assert_eq!(
            groups(&text),
            vec![
                (None, 0..1),
                (Some("body".to_string()), 1..3),
                (Some("lid part".to_string()), 3..5),
                (None, 5..6),
            ]
        );
        // A file with no `o` or `g` is one unnamed group.
        assert_eq!(groups(&format!("{v}f 1 2 3\nf 1 3 4\n")), vec![(None, 0..2)]);
    }

    #[test]
    fn group_lines_do_not_make_groups_without_faces() {
        // Half a million `o` lines and one face: one group, however many
        // names the file declares (a group is a run of faces, and faces
        // are counted against the limits before anything is allocated).
        let mut text = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\n");
        for i in 0..500_000 {
            text += &format!("o n{i}\n");
        }
        text += "f 1 2 3\n";
        assert_eq!(groups(&text), vec![(Some("n499999".to_string()), 0..1)]);
        // A face per group: the groups are bounded by the triangle limit.
        let mut text = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\n");
        for i in 0..2000 {
            text += &format!("o n{i}\nf 1 2 3\n");
        }
        let tight = MeshReadOptions::DEFAULT.with_limits(crate::Limits::DEFAULT.with_max_triangles(1000));
        let e = read_obj(text.as_bytes(), &tight).unwrap_err();
        assert_eq!(e.kind_name(), "limits", "{e}");
        assert_eq!(e.position().and_then(|p| p.line), Some(3 + 2 * 1001));
        assert_eq!(groups(&text).len(), 2000);
    }
}
