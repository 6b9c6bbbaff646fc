//! Superquadric fitting on a TSDF (Marching-Primitives, DESIGN §6).
