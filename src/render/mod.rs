//! Software rendering (stand-in for the render module of the newcomer branch; replaced at merge).

pub mod depth;
pub mod raster;
