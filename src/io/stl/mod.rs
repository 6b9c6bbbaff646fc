//! STL, binary and ASCII: reading (sniffed by the size rule 84 + 50·n) and writing.

mod reader;
pub(crate) use reader::looks_like_stl;
pub use reader::read_stl;
mod writer;
pub use writer::StlWriter;
