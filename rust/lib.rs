//! rptrack's native core: every per-point loop of the tracking pipeline, one module per kernel, and a thin
//! pyo3 layer (`bindings`) that exposes them to Python as `rptrack._core`.
mod args;
pub mod background;
pub mod bindings;
mod box_errors;
mod class_bindings;
pub mod cluster;
#[cfg(test)]
mod cluster_tests;
pub mod components;
pub mod deskew;
mod deskew_bindings;
pub mod fit;
mod fit_bindings;
#[cfg(test)]
mod fit_tests;
pub mod flying_pixels;
mod flying_pixels_bindings;
pub mod grid;
#[cfg(test)]
mod grid_tests;
pub mod ground;
pub mod lsap;
mod lsap_bindings;
pub mod mesh;
pub mod mesh_bindings;
mod mesh_orient;
pub mod obb;
pub mod outliers;
pub mod own_motion;
pub mod par;
pub mod raycast;
pub mod raycast_bindings;
#[cfg(test)]
mod raycast_tests;
pub mod registration;
#[cfg(test)]
mod registration_tests;
pub mod slots;
pub mod split;
pub mod surfaces;
#[cfg(test)]
mod test_rng;
pub mod triangle;
pub mod voxel;
