//! The importer: mesh → TSDF → superquadric fit → nine-type match → `.prim`.

pub mod matching;
