//! Mesh readers and writers: OBJ, STL, glTF / GLB.
