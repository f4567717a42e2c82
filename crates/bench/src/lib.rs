//! # relight-bench: the benchmark protocols of relight and their measures
//!
//! The Extended Yale B ground truth ([`yale`]: T1 transfer, the paper's eq. 13; T2 rotation,
//! eq. 8 and Fig. 6; T3 light direction), measured with the image comparisons of [`metrics`]
//! inside the face mask, computed here and printed by `relight bench` (crates/cli) so that a
//! program other than the command-line tool can run the same protocol and read the same numbers.
//!
//! A benchmark harness, not part of the library API: it reads the data sets itself (the CLI
//! only parses flags, prints and writes the JSON).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod metrics;
pub mod yale;
