//! The ground-truth protocol on the Extended Yale Face Database B (cropped): which photo pairs
//! the benchmark compares, read from the data set's `manifest.csv`, and (in the submodules) the
//! run itself, its medians and its report.
//!
//! * **T1 transfer** (the paper's eq. 13): from the frontal-light photo `A+000E+00` of a subject
//!   to every other photo of the same subject with |azimuth| ≤ 70°, |elevation| ≤ 45°.
//! * **T2 rotation** (eq. 8, the paper's Fig. 6): from the light at azimuth a to a + Δ at the
//!   same elevation, Δ ∈ {±10°, ±20°, ±35°, ±50°}, both photos inside the T1 range.
//! * **T3 light direction**: the dominant direction of each estimated map against the light
//!   vector of the manifest, for every photo in the T1 range.
//!
//! Photos that are "nearly black" are left out of every task ([`is_nearly_black`] on the face
//! pixels, applied once the geometry is known). The rules and the manifest here are pure; the
//! protocol ([`bench_subject`], [`Run`]) reads the photos, and [`Summaries`] and [`Report`]
//! are what `relight bench yale` prints and writes.

mod protocol;
mod summary;

pub use protocol::{bench_subject, Case, DirectionCase, Scores, SubjectResult, BACKS};
pub use summary::{Report, Run, Summaries, Summary};

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context as _;

/// Azimuth steps of the rotation task, degrees.
pub const ROTATION_STEPS: [i32; 8] = [-50, -35, -20, -10, 10, 20, 35, 50];
/// The T1/T2/T3 range: |azimuth| ≤ this.
pub const MAX_AZIMUTH: i32 = 70;
/// The T1/T2/T3 range: |elevation| ≤ this.
pub const MAX_ELEVATION: i32 = 45;
/// A face pixel is dark when its linear value is below this (10/255).
pub const DARK_LEVEL: f32 = 10.0 / 255.0;
/// A photo is nearly black when fewer than this share of its face pixels are at or above
/// [`DARK_LEVEL`]. (A light at 70° leaves about half the face in attached shadow; such photos
/// stay in. Lights from far above or below the range are already excluded by the range.)
pub const MIN_LIT_SHARE: f32 = 0.25;

/// One single-light photo of the manifest.
#[derive(Clone, Debug, PartialEq)]
pub struct Shot {
    /// Path relative to the data folder, as written in the manifest.
    pub file: String,
    /// Subject id, e.g. `"01"`.
    pub subject: String,
    /// Light azimuth in degrees (positive lights the subject's right, the image's left).
    pub azimuth: i32,
    /// Light elevation in degrees.
    pub elevation: i32,
    /// Unit light vector in the camera frame (x image-right, y up, z toward the camera).
    pub light: [f32; 3],
}

impl Shot {
    /// True for the frontal reference `A+000E+00`.
    pub fn is_frontal(&self) -> bool {
        self.azimuth == 0 && self.elevation == 0
    }
    /// True inside |azimuth| ≤ 70°, |elevation| ≤ 45°.
    pub fn in_range(&self) -> bool {
        self.azimuth.abs() <= MAX_AZIMUTH && self.elevation.abs() <= MAX_ELEVATION
    }
}

/// A manifest line that could not be read.
#[derive(Debug, thiserror::Error)]
#[error("manifest.csv line {line}: {reason}")]
pub struct ManifestError {
    /// 1-based line number.
    pub line: usize,
    /// What was wrong.
    pub reason: String,
}

/// Parses `manifest.csv` (`file,subject,pose,azimuth_deg,elevation_deg,ambient,lx,ly,lz`).
/// Ambient photos (no light vector) are skipped; the result is grouped by subject, in order.
pub fn parse_manifest(text: &str) -> Result<BTreeMap<String, Vec<Shot>>, ManifestError> {
    let mut out: BTreeMap<String, Vec<Shot>> = BTreeMap::new();
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, l)| l.trim()).unwrap_or("");
    let want = "file,subject,pose,azimuth_deg,elevation_deg,ambient,lx,ly,lz";
    if header != want {
        return Err(ManifestError {
            line: 1,
            reason: format!("expected the header `{want}`"),
        });
    }
    for (i, line) in lines {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let err = |reason: String| ManifestError {
            line: i + 1,
            reason,
        };
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 9 {
            return Err(err(format!("expected 9 fields, found {}", f.len())));
        }
        if f[5] == "1" {
            continue; // ambient-only photo: no light to compare with
        }
        let int = |s: &str, what: &str| -> Result<i32, ManifestError> {
            s.parse::<i32>()
                .map_err(|_| err(format!("{what} `{s}` is not an integer")))
        };
        let flt = |s: &str, what: &str| -> Result<f32, ManifestError> {
            s.parse::<f32>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(format!("{what} `{s}` is not a number")))
        };
        out.entry(f[1].to_string()).or_default().push(Shot {
            file: f[0].to_string(),
            subject: f[1].to_string(),
            azimuth: int(f[3], "azimuth")?,
            elevation: int(f[4], "elevation")?,
            light: [flt(f[6], "lx")?, flt(f[7], "ly")?, flt(f[8], "lz")?],
        });
    }
    Ok(out)
}

/// Reads `DATA/manifest.csv` and keeps the subjects of `only` (every subject when empty); each
/// of `only` must be in it.
pub fn read_manifest(data: &Path, only: &[String]) -> anyhow::Result<BTreeMap<String, Vec<Shot>>> {
    let manifest_path = data.join("manifest.csv");
    let text = std::fs::read_to_string(&manifest_path)
        .with_context(|| format!("reading {}", manifest_path.display()))?;
    let mut subjects = parse_manifest(&text)?;
    if !only.is_empty() {
        if let Some(s) = only.iter().find(|s| !subjects.contains_key(*s)) {
            anyhow::bail!("subject {s} is not in {}", manifest_path.display());
        }
        subjects.retain(|k, _| only.contains(k));
    }
    Ok(subjects)
}

/// The "not nearly black" rule: true when fewer than [`MIN_LIT_SHARE`] of the face pixels
/// (`inside`) have a linear value of at least [`DARK_LEVEL`] in their brightest channel.
pub fn is_nearly_black(pixels: &[[f32; 3]], inside: &[bool]) -> bool {
    let (mut lit, mut total) = (0usize, 0usize);
    for (p, &m) in pixels.iter().zip(inside) {
        if m {
            total += 1;
            if p[0].max(p[1]).max(p[2]) >= DARK_LEVEL {
                lit += 1;
            }
        }
    }
    total == 0 || (lit as f32) < MIN_LIT_SHARE * total as f32
}

/// A rotation pair of T2: indices into a subject's shot list.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RotationPair {
    /// The photo relit.
    pub from: usize,
    /// The photo it is compared with.
    pub to: usize,
    /// Azimuth step Δ in degrees.
    pub delta: i32,
}

/// All T2 pairs among `shots` whose indices are in `usable`: same elevation, azimuth step in
/// [`ROTATION_STEPS`], both in range.
pub fn rotation_pairs(shots: &[Shot], usable: &[bool]) -> Vec<RotationPair> {
    let mut pairs = Vec::new();
    for (i, a) in shots.iter().enumerate() {
        if !usable[i] || !a.in_range() {
            continue;
        }
        for (j, b) in shots.iter().enumerate() {
            if i == j || !usable[j] || !b.in_range() || a.elevation != b.elevation {
                continue;
            }
            let delta = b.azimuth - a.azimuth;
            if ROTATION_STEPS.contains(&delta) {
                pairs.push(RotationPair {
                    from: i,
                    to: j,
                    delta,
                });
            }
        }
    }
    pairs
}

/// The yaw (degrees, the lighting core's convention: right-handed about +y, a frontal light moves
/// toward the image's right for positive yaw) that carries light `a` to light `b` when both have
/// the same elevation. Computed from the manifest's vectors so no sign convention of the data
/// set's azimuth enters.
pub fn yaw_between(a: [f32; 3], b: [f32; 3]) -> f32 {
    // Under a yaw φ: x' = x cos φ + z sin φ, z' = −x sin φ + z cos φ, so the angle atan2(x, z)
    // grows by φ.
    let ta = a[0].atan2(a[2]);
    let tb = b[0].atan2(b[2]);
    let mut d = (tb - ta).to_degrees();
    while d > 180.0 {
        d -= 360.0;
    }
    while d < -180.0 {
        d += 360.0;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "file,subject,pose,azimuth_deg,elevation_deg,ambient,lx,ly,lz
yaleB01/yaleB01_P00A+000E+00.pgm,01,0,0,0,0,-0.000000,0.000000,1.000000
yaleB01/yaleB01_P00A+010E+00.pgm,01,0,10,0,0,-0.173648,0.000000,0.984808
yaleB01/yaleB01_P00A+020E+00.pgm,01,0,20,0,0,-0.342020,0.000000,0.939693
yaleB01/yaleB01_P00A+095E+00.pgm,01,0,95,0,0,-0.996195,0.000000,-0.087156
yaleB01/yaleB01_P00_Ambient.pgm,01,0,,,1,,,
";

    #[test]
    fn parses_and_skips_ambient() {
        let m = parse_manifest(SAMPLE).unwrap();
        let s = &m["01"];
        assert_eq!(s.len(), 4);
        assert!(s[0].is_frontal());
        assert!(!s[3].in_range());
        assert_eq!(s[2].azimuth, 20);
    }

    #[test]
    fn refuses_bad_lines() {
        assert!(parse_manifest("nonsense\n").is_err());
        let bad = SAMPLE.replace("-0.173648", "x");
        let e = parse_manifest(&bad).unwrap_err();
        assert_eq!(e.line, 3);
    }

    #[test]
    fn pairs_and_yaw() {
        let m = parse_manifest(SAMPLE).unwrap();
        let s = &m["01"];
        let pairs = rotation_pairs(s, &[true; 4]);
        // 0->10, 0->20, 10->0, 10->20, 20->0, 20->10 (the 95° photo is out of range).
        assert_eq!(pairs.len(), 6);
        let p = pairs.iter().find(|p| p.from == 0 && p.to == 1).unwrap();
        assert_eq!(p.delta, 10);
        // Positive azimuth lights the image's left: going 0 -> +10 moves the light to the left,
        // a negative yaw in the lighting core's convention.
        let yaw = yaw_between(s[0].light, s[1].light);
        assert!((yaw + 10.0).abs() < 1e-3, "yaw {yaw}");
        let pairs = rotation_pairs(s, &[true, false, true, true]);
        assert_eq!(pairs.len(), 2);
    }

    #[test]
    fn nearly_black_rule() {
        let dark = vec![[0.01f32; 3]; 10];
        let mut some = dark.clone();
        for p in some.iter_mut().take(3) {
            *p = [0.2; 3];
        }
        let inside = vec![true; 10];
        assert!(is_nearly_black(&dark, &inside));
        assert!(!is_nearly_black(&some, &inside));
        assert!(is_nearly_black(&some, &[false; 10]));
    }
}
