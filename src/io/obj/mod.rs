//! Wavefront OBJ: reading (polygons triangulated, every object and group) and writing.

mod writer;
pub use writer::ObjWriter;
