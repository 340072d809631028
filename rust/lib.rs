//! rptrack's native core: every per-point loop of the tracking pipeline.
pub mod bindings;
