//! # relight: relight the faces in photographs
//!
//! (The library API is being written.)
#![forbid(unsafe_code)]

pub mod lighting;
