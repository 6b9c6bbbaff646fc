//! Wavefront OBJ: reading (polygons triangulated, every object and group) and writing.
