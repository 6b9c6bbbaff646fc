//! Fuzz target for the `.prim` decoder: binary and JSON readers and the
//! validator, on one input. Size-capped so a run stays fast; a panic, a
//! hang or a large allocation is a bug.
#![no_main]

use libfuzzer_sys::fuzz_target;
use prim::format::{self, json, ReadOptions, WriteOptions};

fuzz_target!(|data: &[u8]| {
    if data.len() > 64 * 1024 {
        return;
    }
    // Small limits: a file must not make the reader allocate in proportion
    // to a count it has not checked.
    let opts = ReadOptions::DEFAULT.with_limits(prim::Limits::DEFAULT.with_max_alloc(16 << 20));
    let a = format::from_bytes(data, &opts);
    let b = format::from_reader(data, &opts);
    assert_eq!(a.is_ok(), b.is_ok(), "from_bytes and from_reader disagree");
    let report = format::validate(data, &opts);
    assert_eq!(a.is_ok(), report.is_empty(), "validate disagrees with from_bytes");
    if let Ok(m) = a {
        // A valid file re-encodes and decodes to the same model, also through JSON.
        let bytes = format::to_vec(&m, &WriteOptions::DEFAULT).expect("encode");
        let again = format::from_bytes(&bytes, &opts).expect("re-decode");
        assert_eq!(again, m);
        let text = json::to_string(&m);
        assert_eq!(json::from_slice(text.as_bytes(), &opts).expect("json"), m);
    }
    let _ = json::from_slice(data, &opts);
});
