//! STL, binary and ASCII: reading (sniffed by the size rule 84 + 50·n) and writing.

mod writer;
pub use writer::StlWriter;
