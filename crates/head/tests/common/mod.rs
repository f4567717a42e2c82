//! Test helpers of relight-head: the head scan (ground truth for the whole head's normals),
//! shared with the ratio stage's tests.

#[path = "../../../ratio/tests/headscan/mod.rs"]
pub mod headscan;

/// `v` scaled to unit length.
pub fn unit(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}
