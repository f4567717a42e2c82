//! # relight-bench: the benchmark protocols of relight and their measures
//!
//! Three benchmarks, computed here and printed by `relight bench` (crates/cli), so that a
//! program other than the command-line tool can run the same protocol and read the same
//! numbers:
//!
//! * [`yale`]: ground truth on the Extended Yale Face Database B (cropped) — T1 transfer (the
//!   paper's eq. 13), T2 rotation (eq. 8, Fig. 6) and T3 light direction, measured with the
//!   image comparisons of [`metrics`] inside the face mask;
//! * [`head`]: ground truth for the whole head — the reference data's head scan rendered under
//!   directional lights with ambient, relit by transfer and rotation with the face's region and
//!   the whole head's, scored over the whole head, the face and the rest of the head;
//! * [`batch`]: the throughput of the batch on ~1-megapixel JPEGs against decoding and
//!   re-encoding the same photos, and the time of each stage of the per-photo work.
//!
//! A benchmark harness, not part of the library API: it reads the data sets and writes its work
//! files itself (the CLI only parses flags, prints and writes the JSON). It depends on
//! `relight` for everything but the stage profile, which must time steps the library joins into
//! one call — the JPEG decode apart from the linear conversion and the encode apart from the
//! conversion back (`relight-photo`), detection apart from the mesh and rasterization apart from
//! the estimate (`relight-face`) — and so names those stage crates directly.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod batch;
pub mod head;
pub mod metrics;
pub mod yale;
