//! STL reading, binary and ASCII, with byte offsets (binary) and line
//! numbers (ASCII) in every error.
//!
//! # Which kind a file is
//! 1. A file of exactly 84 + 50·n bytes, where n is the little-endian u32 at
//!    byte 80, is binary — even when its 80-byte header begins with `solid`
//!    (many exporters write that).
//! 2. Otherwise a file whose first word is `solid` and whose first kilobyte
//!    is printable text containing `facet` or `endsolid` is ASCII.
//! 3. Anything else is read as binary: fewer bytes than the facet count needs
//!    is an error at the first incomplete facet; extra bytes after the last
//!    facet are ignored with a warning.
//!
//! `stl_io` is not used for reading: it takes an ASCII file beginning with a
//! bare `solid` line for binary (docs/design.md §9) and reports no positions.
//!
//! # What is accepted beyond the letter of the format
//! - ASCII: keywords in any case (`ENDLOOP`); several `solid … endsolid` blocks in one file; any whitespace and
//!   line endings; a missing `facet normal` vector is not required (normals are
//!   ignored — orientation comes from the vertex order).
//! - Binary: the attribute byte count is ignored.

use crate::error::{Error, Position, Result};
use crate::io::read::{check_counts, finish, MeshRead, MeshReadOptions, Soup};
use crate::io::FileFormat;

/// Reads an STL file (binary or ASCII, decided as in the module docs).
pub fn read_stl(bytes: &[u8], options: &MeshReadOptions) -> Result<MeshRead> {
    let soup = if is_binary_by_size(bytes) || !looks_ascii(bytes) {
        read_binary(bytes, options)?
    } else {
        read_ascii(bytes, options)?
    };
    finish(soup, FileFormat::Stl, options)
}

/// True when the content is an STL by rule 1 or 2 of the module docs.
pub(crate) fn looks_like_stl(bytes: &[u8]) -> bool {
    is_binary_by_size(bytes) || looks_ascii(bytes)
}

fn binary_count(bytes: &[u8]) -> Option<u64> {
    let c = bytes.get(80..84)?;
    Some(u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as u64)
}

fn is_binary_by_size(bytes: &[u8]) -> bool {
    binary_count(bytes).is_some_and(|n| bytes.len() as u64 == 84 + 50 * n)
}

fn looks_ascii(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(1024)];
    let text_like = head
        .iter()
        .all(|&b| b == b'\n' || b == b'\r' || b == b'\t' || (0x20..0x7f).contains(&b));
    let Ok(s) = std::str::from_utf8(head) else { return false };
    let mut words = s.split_whitespace();
    let lower = s.to_ascii_lowercase();
    text_like
        && words.next().is_some_and(|w| w.eq_ignore_ascii_case("solid"))
        && (lower.contains("facet") || lower.contains("endsolid"))
}

fn read_binary(bytes: &[u8], options: &MeshReadOptions) -> Result<Soup> {
    let Some(n) = binary_count(bytes) else {
        return Err(Error::format(
            Position::byte(bytes.len() as u64),
            None,
            format!("binary STL needs an 84-byte header, the file has {} bytes", bytes.len()),
        ));
    };
    let available = (bytes.len() as u64 - 84) / 50;
    if available < n {
        let end = 84 + 50 * available;
        return Err(Error::format(
            Position::byte(end),
            None,
            format!(
                "binary STL header (byte 80) says {n} facets, but the file holds only {available} complete \
                 facet(s) and {} byte(s) of the next",
                bytes.len() as u64 - end
            ),
        ));
    }
    check_counts(&options.limits, &Position::byte(80), n.saturating_mul(3), n)?;
    let mut soup = Soup::new(&options.limits, bytes.len())?;
    soup.reserve_mesh(&Position::byte(80), n.saturating_mul(3), n)?;
    let extra = bytes.len() as u64 - (84 + 50 * n);
    if extra > 0 {
        soup.warn(
            Position::byte(84 + 50 * n),
            format!("ignored {extra} byte(s) after the last of {n} facets"),
        );
    }
    let n = n as usize;
    for f in 0..n {
        let rec = 84 + 50 * f;
        for k in 0..3 {
            let at = rec + 12 + 12 * k;
            let mut p = [0f32; 3];
            for (j, c) in p.iter_mut().enumerate() {
                let o = at + 4 * j;
                *c = f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
                if !c.is_finite() {
                    return Err(Error::format(
                        Position::record(f as u64, Some(o as u64)),
                        None,
                        format!("facet {f} vertex {k} has a non-finite coordinate {c}"),
                    ));
                }
            }
            soup.positions.push(p);
        }
        let b = 3 * f as u32;
        soup.triangles.push([b, b + 1, b + 2]);
    }
    Ok(soup)
}

fn read_ascii(bytes: &[u8], options: &MeshReadOptions) -> Result<Soup> {
    let mut soup = Soup::new(&options.limits, bytes.len())?;
    let mut tokens = Tokens::new(bytes);
    while let Some((word, line)) = tokens.next()? {
        if !word.eq_ignore_ascii_case("solid") {
            return Err(Error::format(
                Position::line(line),
                None,
                format!("expected `solid`, found `{word}`"),
            ));
        }
        // The solid's name: every word up to the first `facet` / `endsolid`.
        let mut word = loop {
            match tokens.next()? {
                Some((w, l)) if is_kw(&w, "facet") || is_kw(&w, "endsolid") => break (w, l),
                Some(_) => continue,
                None => {
                    return Err(Error::format(
                        Position::line(tokens.line),
                        None,
                        "file ends inside `solid`",
                    ))
                }
            }
        };
        while is_kw(&word.0, "facet") {
            // `normal nx ny nz` (ignored), `outer loop`, 3 vertices, `endloop`, `endfacet`.
            tokens.expect("normal")?;
            for _ in 0..3 {
                tokens.number()?;
            }
            tokens.expect("outer")?;
            tokens.expect("loop")?;
            // Three vertices and a triangle, 12 bytes each, in the read's budget.
            soup.budget.reserve(
                Position::line(tokens.line),
                "read memory (mesh vertices and triangles)",
                4,
                12,
            )?;
            let base = soup.positions.len() as u32;
            for _ in 0..3 {
                tokens.expect("vertex")?;
                let mut p = [0f32; 3];
                for c in &mut p {
                    let (v, l) = tokens.number()?;
                    *c = v as f32;
                    if !c.is_finite() {
                        return Err(Error::format(
                            Position::line(l),
                            None,
                            format!("non-finite coordinate {v}"),
                        ));
                    }
                }
                soup.positions.push(p);
            }
            tokens.expect("endloop")?;
            tokens.expect("endfacet")?;
            soup.triangles.push([base, base + 1, base + 2]);
            check_counts(
                &options.limits,
                &Position::line(tokens.line),
                soup.positions.len() as u64,
                soup.triangles.len() as u64,
            )?;
            word = match tokens.next()? {
                Some(w) => w,
                None => {
                    return Err(Error::format(
                        Position::line(tokens.line),
                        None,
                        "file ends without `endsolid`",
                    ))
                }
            };
        }
        if !is_kw(&word.0, "endsolid") {
            return Err(Error::format(
                Position::line(word.1),
                None,
                format!("expected `facet` or `endsolid`, found `{}`", word.0),
            ));
        }
        // `endsolid` may repeat the name on its line; skip to the next `solid`.
        let end_line = word.1;
        loop {
            match tokens.peek()? {
                Some((w, l)) if l == end_line && !is_kw(&w, "solid") => {
                    tokens.next()?;
                }
                _ => break,
            }
        }
    }
    Ok(soup)
}

fn is_kw(word: &str, kw: &str) -> bool {
    word.eq_ignore_ascii_case(kw)
}

/// Whitespace-separated words with their 1-based line numbers.
struct Tokens<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: u64,
    peeked: Option<(String, u64)>,
}

impl<'a> Tokens<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        Tokens {
            bytes,
            pos: 0,
            line: 1,
            peeked: None,
        }
    }
    fn peek(&mut self) -> Result<Option<(String, u64)>> {
        if self.peeked.is_none() {
            self.peeked = self.scan()?;
        }
        Ok(self.peeked.clone())
    }
    fn next(&mut self) -> Result<Option<(String, u64)>> {
        if let Some(p) = self.peeked.take() {
            return Ok(Some(p));
        }
        self.scan()
    }
    fn scan(&mut self) -> Result<Option<(String, u64)>> {
        while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_whitespace() {
            if self.bytes[self.pos] == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
        if self.pos >= self.bytes.len() {
            return Ok(None);
        }
        let start = self.pos;
        while self.pos < self.bytes.len() && !self.bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        let word = std::str::from_utf8(&self.bytes[start..self.pos])
            .map_err(|_| Error::format(Position::line(self.line), None, "not UTF-8 text"))?;
        Ok(Some((word.to_string(), self.line)))
    }
    fn expect(&mut self, want: &str) -> Result<()> {
        match self.next()? {
            Some((w, _)) if w.eq_ignore_ascii_case(want) => Ok(()),
            Some((w, l)) => Err(Error::format(
                Position::line(l),
                None,
                format!("expected `{want}`, found `{w}`"),
            )),
            None => Err(Error::format(
                Position::line(self.line),
                None,
                format!("file ends where `{want}` was expected (truncated?)"),
            )),
        }
    }
    fn number(&mut self) -> Result<(f64, u64)> {
        match self.next()? {
            Some((w, l)) => w
                .parse::<f64>()
                .map(|v| (v, l))
                .map_err(|_| Error::format(Position::line(l), None, format!("`{w}` is not a number"))),
            None => Err(Error::format(
                Position::line(self.line),
                None,
                "file ends where a number was expected (truncated?)",
            )),
        }
    }
}
