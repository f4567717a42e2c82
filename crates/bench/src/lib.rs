//! # relight-bench: the benchmark protocols of relight and their measures
//!
//! The Extended Yale B ground truth ([`yale`]: T1 transfer, the paper's eq. 13; T2 rotation,
//! eq. 8 and Fig. 6; T3 light direction), measured with the image comparisons of [`metrics`]
//! inside the face mask. A benchmark harness, not part of the library API.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod metrics;
pub mod yale;
