//! NumPy `.npy` arrays of floats (format versions 1–3), read and written
//! explicitly: the TSDF grids of `prim tsdf` and `prim fuse`, depth maps.
//!
//! Reading accepts `<f4` and `<f8`, C or Fortran order, any rank, and gives
//! C-order `f32` values; every count is checked against the [`Limits`] before
//! anything is allocated. Writing gives `<f4`, C order, version 1.0, with
//! the header padded so the data starts on a 64-byte boundary.

use crate::error::{Error, Position, Result};
use crate::limits::Limits;

const SEC: Option<&str> = Some("NumPy .npy format");

/// Parses a `.npy` float array into its shape and C-order `f32` values.
/// Values are returned as stored (non-finite ones included); the caller
/// decides what they mean.
pub fn read_f32(bytes: &[u8], limits: &Limits) -> Result<(Vec<usize>, Vec<f32>)> {
    if !bytes.starts_with(b"\x93NUMPY") {
        return Err(Error::format(Position::byte(0), SEC, "missing the \\x93NUMPY magic"));
    }
    let (major, minor) = (bytes.get(6).copied(), bytes.get(7).copied());
    let ends = || Error::format(Position::byte(8), SEC, "file ends inside the header length");
    let (hlen, hstart) = match major {
        Some(1) => {
            let b = bytes.get(8..10).ok_or_else(ends)?;
            (u16::from_le_bytes([b[0], b[1]]) as usize, 10usize)
        }
        Some(2) | Some(3) => {
            let b = bytes.get(8..12).ok_or_else(ends)?;
            (u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize, 12)
        }
        _ => {
            return Err(Error::unsupported(
                Position::byte(6),
                format!(".npy version {major:?}.{minor:?} (1, 2 and 3 are read)"),
            ))
        }
    };
    let Some(header) = bytes.get(hstart..hstart.saturating_add(hlen)) else {
        return Err(Error::format(
            Position::byte(hstart as u64),
            SEC,
            format!("header of {hlen} bytes runs past the end of the file"),
        ));
    };
    let header = std::str::from_utf8(header)
        .map_err(|_| Error::format(Position::byte(hstart as u64), SEC, "header is not text"))?;
    let at = || Position::byte(hstart as u64);
    let field = |key: &str| -> Option<&str> {
        let k = header.find(&format!("'{key}'"))?;
        let rest = &header[k + key.len() + 2..];
        Some(rest.trim_start().strip_prefix(':')?.trim_start())
    };
    let descr = field("descr")
        .and_then(|r| r.strip_prefix('\''))
        .and_then(|r| r.split('\'').next())
        .ok_or_else(|| Error::format(at(), SEC, "header has no 'descr'"))?;
    let width = match descr {
        "<f4" => 4,
        "<f8" => 8,
        other => {
            return Err(Error::unsupported(
                at(),
                format!("dtype {other:?} (float32 '<f4' or float64 '<f8' arrays are read)"),
            ))
        }
    };
    let fortran = match field("fortran_order") {
        Some(r) if r.starts_with("False") => false,
        Some(r) if r.starts_with("True") => true,
        _ => return Err(Error::format(at(), SEC, "header has no boolean 'fortran_order'")),
    };
    let shape_text = field("shape")
        .and_then(|r| r.strip_prefix('('))
        .and_then(|r| r.split(')').next())
        .ok_or_else(|| Error::format(at(), SEC, "header has no 'shape' tuple"))?;
    let dims: Vec<u64> = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<u64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| Error::format(at(), SEC, format!("shape ({shape_text}) is not a tuple of integers")))?;
    let count = dims
        .iter()
        .try_fold(1u64, |acc, &d| acc.checked_mul(d))
        .unwrap_or(u64::MAX);
    limits.check_alloc(at(), "array bytes", count, 4)?;
    let data_at = hstart + hlen;
    let need = count.saturating_mul(width as u64);
    let have = (bytes.len() - data_at) as u64;
    if have != need {
        return Err(Error::format(
            Position::byte(data_at as u64),
            SEC,
            format!("shape ({shape_text}) of {width}-byte samples needs {need} data bytes, the file has {have}"),
        ));
    }
    let dims: Vec<usize> = dims.iter().map(|&d| d as usize).collect();
    let data = &bytes[data_at..];
    let read = |i: usize| -> f32 {
        let o = i * width;
        if width == 4 {
            f32::from_le_bytes([data[o], data[o + 1], data[o + 2], data[o + 3]])
        } else {
            let mut b = [0u8; 8];
            b.copy_from_slice(&data[o..o + 8]);
            f64::from_le_bytes(b) as f32
        }
    };
    let count = count as usize;
    let values: Vec<f32> = if fortran && dims.len() > 1 {
        // C index → multi-index → Fortran offset.
        let mut out = Vec::with_capacity(count);
        let mut idx = vec![0usize; dims.len()];
        for _ in 0..count {
            let mut src = 0usize;
            for k in (0..dims.len()).rev() {
                src = src * dims[k] + idx[k];
            }
            out.push(read(src));
            for k in (0..dims.len()).rev() {
                idx[k] += 1;
                if idx[k] < dims[k] {
                    break;
                }
                idx[k] = 0;
            }
        }
        out
    } else {
        (0..count).map(read).collect()
    };
    Ok((dims, values))
}

/// The byte offset of the data of a `.npy` file read by [`read_f32`]
/// (for positions in messages about individual samples).
pub fn data_offset(bytes: &[u8]) -> usize {
    match bytes.get(6) {
        Some(1) => {
            10 + bytes
                .get(8..10)
                .map_or(0, |b| u16::from_le_bytes([b[0], b[1]]) as usize)
        }
        _ => {
            12 + bytes
                .get(8..12)
                .map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        }
    }
}

/// Encodes `data` (C order) of shape `dims` as a float32 `.npy` file.
pub fn encode_f32(dims: &[usize], data: &[f32]) -> Result<Vec<u8>> {
    let count: usize = dims.iter().product();
    if count != data.len() {
        return Err(Error::internal(format!("{} values for shape {dims:?}", data.len())));
    }
    let shape = match dims {
        [d] => format!("({d},)"),
        _ => format!(
            "({})",
            dims.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")
        ),
    };
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}");
    // Pad so magic (6) + version (2) + length (2) + header is a multiple of 64.
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    let header = format!("{dict}{}\n", " ".repeat(pad));
    let len = u16::try_from(header.len()).map_err(|_| Error::internal("npy header too long"))?;
    let mut out = Vec::with_capacity(10 + header.len() + 4 * data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Byte offset of `needle` in `bytes` (the magic is not UTF-8).
    fn find(bytes: &[u8], needle: &[u8]) -> usize {
        bytes.windows(needle.len()).position(|w| w == needle).unwrap()
    }

    #[test]
    fn round_trip_any_rank() {
        for dims in [vec![5], vec![3, 4], vec![2, 3, 4]] {
            let n: usize = dims.iter().product();
            let data: Vec<f32> = (0..n).map(|i| i as f32 * 0.5 - 1.0).collect();
            let bytes = encode_f32(&dims, &data).unwrap();
            assert_eq!(data_offset(&bytes) % 64, 0);
            let (d, v) = read_f32(&bytes, &Limits::DEFAULT).unwrap();
            assert_eq!(d, dims);
            assert_eq!(v, data);
        }
    }

    #[test]
    fn fortran_order_is_transposed_to_c_order() {
        // A (2, 3) array stored column-major: C order is 0 1 2 / 3 4 5.
        let mut bytes = encode_f32(&[2, 3], &[0.0, 3.0, 1.0, 4.0, 2.0, 5.0]).unwrap();
        let at = find(&bytes, b"False");
        bytes.splice(at..at + 5, b"True ".iter().copied());
        let (_, v) = read_f32(&bytes, &Limits::DEFAULT).unwrap();
        assert_eq!(v, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    }

    #[test]
    fn a_huge_shape_is_refused_before_allocation() {
        let mut bytes = encode_f32(&[1], &[0.0]).unwrap();
        let at = find(&bytes, b"(1,)");
        bytes.splice(at..at + 4, b"(99999999, 99999999)".iter().copied());
        let err = read_f32(&bytes, &Limits::DEFAULT).unwrap_err();
        assert_eq!(err.kind_name(), "limits");
    }
}
