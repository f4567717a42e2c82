//! Test helpers of relight-head: the head scan (ground truth for the whole head's normals).

pub mod headscan;
