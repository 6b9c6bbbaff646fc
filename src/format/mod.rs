//! The `.prim` codec: bytes ↔ records, as spec/prim-format.md defines them.
