//! Wavefront OBJ: reading (polygons triangulated, every object and group) and writing.

mod reader;
pub use reader::read_obj;
mod writer;
pub use writer::ObjWriter;
