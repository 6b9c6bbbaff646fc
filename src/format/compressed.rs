//! spec §7.1: the `RECZ` chunk, the record array compressed as one zlib
//! stream (RFC 1950 framing around RFC 1951 deflate data).
//!
//! The reference writer compresses at level 9 with `flate2`'s default
//! (miniz_oxide) backend, so the same records always give the same bytes.

use flate2::bufread::ZlibDecoder;
use flate2::write::ZlibEncoder;
use std::io::{Read, Write};

/// §7.1: the compression level of the reference writer.
pub const LEVEL: u32 = 9;

/// Compresses `raw` as one zlib stream at [`LEVEL`].
pub fn compress(raw: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut enc = ZlibEncoder::new(Vec::new(), flate2::Compression::new(LEVEL));
    enc.write_all(raw)?;
    enc.finish()
}

/// Decompresses a `RECZ` chunk that must inflate to exactly `expected` bytes
/// (rule §8.15). Reads at most `expected + 1` bytes, so a stream that claims
/// more cannot make us allocate more; the stream must end exactly at the end
/// of the chunk.
pub fn decompress(data: &[u8], expected: u64) -> Result<Vec<u8>, String> {
    let mut dec = ZlibDecoder::new(data);
    let mut out = Vec::new();
    let got = (&mut dec)
        .take(expected.saturating_add(1))
        .read_to_end(&mut out)
        .map_err(|e| format!("the zlib stream is corrupt: {e}"))?;
    if got as u64 != expected {
        return Err(if got as u64 > expected {
            format!("the zlib stream inflates to more than primitive_count × record_size = {expected} bytes")
        } else {
            format!("the zlib stream inflates to {got} bytes, not primitive_count × record_size = {expected}")
        });
    }
    // Exactly `expected` bytes came out; the stream must also be finished
    // (one more read gives 0) and followed by nothing.
    let mut probe = [0u8; 1];
    match dec.read(&mut probe) {
        Ok(0) => {}
        Ok(_) => return Err(format!("the zlib stream inflates to more than {expected} bytes")),
        Err(e) => return Err(format!("the zlib stream is corrupt: {e}")),
    }
    let rest = dec.into_inner().len();
    if rest != 0 {
        return Err(format!(
            "{rest} bytes follow the end of the zlib stream inside the chunk"
        ));
    }
    Ok(out)
}
