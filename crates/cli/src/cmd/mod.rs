//! One module per command; each has `Args` (clap) and `run`.
pub mod apply;
pub mod batch;
pub mod bench;
pub mod edit;
pub mod estimate;
pub mod geometry;
pub mod light;
pub mod rotate;
pub mod sphere;
pub mod studio;
pub mod transfer;
