//! One module per command; each has `Args` (clap) and `run`.
pub mod light;
pub mod sphere;
pub mod geometry;
pub mod estimate;
pub mod rotate;
pub mod apply;
pub mod transfer;
pub mod edit;
pub mod batch;
pub mod bench;
pub mod studio;
