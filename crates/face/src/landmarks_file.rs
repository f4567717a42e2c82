//! Landmark files: face geometry found once and reused, or feature points a person clicked.
//!
//! The paper's §6 route fits a generic mesh to feature points; these files carry those points,
//! or a full 468-point mesh, into the stage that rasterizes the normals n(v) of eq. 1–2 and 16.
//! No equation of the paper is implemented here: this is the file format, parsed from bytes (no
//! IO in this crate) with sizes limited before anything large is allocated.
//!
//! # Format (a): `landmarks.json`, as written by `relight geometry`
//!
//! ```json
//! {
//!   "version": 1,
//!   "image": {"width": 512, "height": 512},
//!   "faces": [
//!     {
//!       "bbox": [x, y, w, h],
//!       "score": 0.98,
//!       "landmarks": [[x, y, z], "… 468 points in MediaPipe's order …"]
//!     }
//!   ]
//! }
//! ```
//!
//! - `image`: width and height in pixels of the upright (EXIF-oriented) photo the points belong to.
//! - `bbox`: the face's box `[x, y, w, h]` in image pixels (x right, y down, from the top-left
//!   corner of the image).
//! - `score`: detection/presence score in [0, 1] (1.0 for fitted feature points).
//! - `landmarks`: exactly 468 `[x, y, z]`, image pixels; `z` is depth in pixels on the scale of
//!   x, smaller is closer to the camera, mean about 0.
//!
//! # Format (b): feature points a person writes
//!
//! ```json
//! {"version": 1, "points": [{"index": 33, "xy": [211.0, 190.5]}, {"index": 263, "xy": [301, 188]}]}
//! ```
//!
//! or, for several faces, `{"version": 1, "faces": [{"points": [...]}, {"points": [...]}]}`.
//! `index` is a mesh landmark (0–467; the ones a person can click: eye corners 33, 133, 362,
//! 263, nose tip 1, mouth corners 61, 291, chin 152, face outline 234, 454, 10), `xy` its
//! position in image pixels of the upright photo. At least 4 points a face (checked by
//! [`crate::manual::fit_feature_points`]).
//!
//! # Limits and errors
//!
//! Files over [`MAX_BYTES`] (64 MiB) and lists over [`MAX_FACES`] faces are refused; every
//! error is one line that names the field (`faces[2].landmarks[17][1]: …`). Unknown fields are
//! errors (they are most often typos). Parsing never panics (fuzzed, and property-tested).

use crate::canonical::NUM_LANDMARKS;
use crate::manual::FeaturePoint;
use crate::types::Face;
use relight_sh::json::one_line;
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;
use std::fmt::{self, Write as _};
use std::marker::PhantomData;

/// The format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;
/// Largest landmark file accepted, in bytes.
pub const MAX_BYTES: usize = 64 << 20;
/// Most faces one file may hold.
pub const MAX_FACES: usize = 100;
/// Largest image side a landmark file may declare.
pub const MAX_IMAGE_SIDE: u32 = 1 << 20;
/// Largest |coordinate| accepted, in pixels (keeps later arithmetic finite and bounded).
pub const MAX_COORD: f32 = 1.0e6;

/// What a landmark file holds.
#[derive(Clone, Debug, PartialEq)]
pub enum LandmarkInput {
    /// Format (a): full meshes, for an image of the given size.
    Mesh {
        /// Image width in pixels.
        width: u32,
        /// Image height in pixels.
        height: u32,
        /// The faces (at least one).
        faces: Vec<Face>,
    },
    /// Format (b): feature points, one list per face (at least one face).
    Points {
        /// Each face's points.
        faces: Vec<Vec<FeaturePoint>>,
    },
}

/// Why a landmark file was refused. Every message is one line naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LandmarksError {
    /// The file is larger than [`MAX_BYTES`].
    #[error("landmark file is {bytes} bytes; the limit is {limit} bytes")]
    TooLarge {
        /// Size of the file.
        bytes: usize,
        /// The limit.
        limit: usize,
    },
    /// Not JSON of the expected shape.
    #[error("landmark file: {field}: {message}")]
    Json {
        /// Path of the field (`.` when the document itself).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// Well-formed JSON with a value that is not allowed.
    #[error("landmark file: {field}: {message}")]
    Invalid {
        /// Path of the field.
        field: String,
        /// What is wrong.
        message: String,
    },
}

fn invalid(field: impl Into<String>, message: impl Into<String>) -> LandmarksError {
    LandmarksError::Invalid {
        field: one_line(field.into()),
        message: one_line(message.into()),
    }
}

/// A sequence that refuses to grow past `MAX` elements while it is parsed, so a hostile file
/// cannot make us allocate more than the limit.
struct Bounded<T, const MAX: usize>(Vec<T>);

impl<'de, T: Deserialize<'de>, const MAX: usize> Deserialize<'de> for Bounded<T, MAX> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T, const MAX: usize>(PhantomData<T>);
        impl<'de, T: Deserialize<'de>, const MAX: usize> Visitor<'de> for V<T, MAX> {
            type Value = Bounded<T, MAX>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                write!(f, "a list of at most {MAX} entries")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(MAX));
                while let Some(x) = seq.next_element()? {
                    if out.len() == MAX {
                        return Err(de::Error::custom(format!("more than {MAX} entries")));
                    }
                    out.push(x);
                }
                Ok(Bounded(out))
            }
        }
        d.deserialize_seq(V::<T, MAX>(PhantomData))
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    version: u32,
    image: Option<RawImage>,
    faces: Option<Bounded<RawFace, MAX_FACES>>,
    points: Option<Bounded<RawPoint, NUM_LANDMARKS>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawImage {
    width: u32,
    height: u32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFace {
    bbox: Option<[f32; 4]>,
    score: Option<f32>,
    landmarks: Option<Bounded<[f32; 3], NUM_LANDMARKS>>,
    points: Option<Bounded<RawPoint, NUM_LANDMARKS>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPoint {
    index: u32,
    xy: [f32; 2],
}

/// Parses a landmark file of either format (see the module docs).
pub fn parse_landmarks(bytes: &[u8]) -> Result<LandmarkInput, LandmarksError> {
    if bytes.len() > MAX_BYTES {
        return Err(LandmarksError::TooLarge {
            bytes: bytes.len(),
            limit: MAX_BYTES,
        });
    }
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let raw: RawFile = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let field = one_line(e.path().to_string());
        LandmarksError::Json {
            field,
            message: one_line(e.into_inner().to_string()),
        }
    })?;
    de.end().map_err(|e| LandmarksError::Json {
        field: ".".into(),
        message: one_line(e.to_string()),
    })?;

    if raw.version != FORMAT_VERSION {
        return Err(invalid(
            "version",
            format!(
                "unsupported version {} (this build reads {FORMAT_VERSION})",
                raw.version
            ),
        ));
    }
    match (raw.faces, raw.points) {
        (Some(_), Some(_)) => Err(invalid(".", "has both `faces` and `points`; use one")),
        (None, None) => Err(invalid(".", "has neither `faces` nor `points`")),
        (None, Some(points)) => {
            if raw.image.is_some() {
                return Err(invalid(
                    "image",
                    "only allowed with `faces` holding `landmarks`",
                ));
            }
            Ok(LandmarkInput::Points {
                faces: vec![points_of("points", points.0)?],
            })
        }
        (Some(faces), None) => {
            let faces = faces.0;
            if faces.is_empty() {
                return Err(invalid("faces", "is empty"));
            }
            let mesh = faces[0].landmarks.is_some();
            if mesh {
                let image = raw
                    .image
                    .ok_or_else(|| invalid("image", "missing (needed with `landmarks`)"))?;
                for (name, v) in [("image.width", image.width), ("image.height", image.height)] {
                    if v == 0 || v > MAX_IMAGE_SIDE {
                        return Err(invalid(name, format!("{v} is not in 1..={MAX_IMAGE_SIDE}")));
                    }
                }
                let faces = faces
                    .into_iter()
                    .enumerate()
                    .map(|(i, f)| mesh_face(i, f))
                    .collect::<Result<Vec<_>, _>>()?;
                Ok(LandmarkInput::Mesh {
                    width: image.width,
                    height: image.height,
                    faces,
                })
            } else {
                if raw.image.is_some() {
                    return Err(invalid(
                        "image",
                        "only allowed with `faces` holding `landmarks`",
                    ));
                }
                let faces = faces
                    .into_iter()
                    .enumerate()
                    .map(|(i, f)| {
                        let at = format!("faces[{i}]");
                        if f.landmarks.is_some() {
                            return Err(invalid(at, "has `landmarks`, but faces[0] has `points`"));
                        }
                        if f.bbox.is_some() || f.score.is_some() {
                            return Err(invalid(
                                at,
                                "`bbox` and `score` belong to faces with `landmarks`",
                            ));
                        }
                        let points = f.points.ok_or_else(|| invalid(&at, "missing `points`"))?;
                        points_of(&format!("{at}.points"), points.0)
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                Ok(LandmarkInput::Points { faces })
            }
        }
    }
}

fn check_coord(field: impl FnOnce() -> String, v: f32) -> Result<(), LandmarksError> {
    if !v.is_finite() {
        return Err(invalid(field(), "is not a finite number"));
    }
    if v.abs() > MAX_COORD {
        return Err(invalid(
            field(),
            format!("{v} is beyond ±{MAX_COORD} pixels"),
        ));
    }
    Ok(())
}

fn mesh_face(i: usize, f: RawFace) -> Result<Face, LandmarksError> {
    let at = format!("faces[{i}]");
    if f.points.is_some() {
        return Err(invalid(&at, "has `points`, but faces[0] has `landmarks`"));
    }
    let bbox = f.bbox.ok_or_else(|| invalid(&at, "missing `bbox`"))?;
    for (k, &v) in bbox.iter().enumerate() {
        check_coord(|| format!("{at}.bbox[{k}]"), v)?;
    }
    if bbox[2] < 0.0 || bbox[3] < 0.0 {
        return Err(invalid(
            format!("{at}.bbox"),
            "width and height must not be negative",
        ));
    }
    let score = f.score.ok_or_else(|| invalid(&at, "missing `score`"))?;
    if !(0.0..=1.0).contains(&score) {
        return Err(invalid(
            format!("{at}.score"),
            format!("{score} is not in [0, 1]"),
        ));
    }
    let landmarks = f
        .landmarks
        .ok_or_else(|| invalid(&at, "missing `landmarks`"))?
        .0;
    if landmarks.len() != NUM_LANDMARKS {
        return Err(invalid(
            format!("{at}.landmarks"),
            format!(
                "has {} points; a face mesh has {NUM_LANDMARKS}",
                landmarks.len()
            ),
        ));
    }
    for (j, p) in landmarks.iter().enumerate() {
        for (k, &v) in p.iter().enumerate() {
            check_coord(|| format!("{at}.landmarks[{j}][{k}]"), v)?;
        }
    }
    Ok(Face {
        bbox,
        score,
        landmarks,
    })
}

fn points_of(at: &str, raw: Vec<RawPoint>) -> Result<Vec<FeaturePoint>, LandmarksError> {
    if raw.is_empty() {
        return Err(invalid(at, "is empty"));
    }
    let mut seen = [false; NUM_LANDMARKS];
    raw.into_iter()
        .enumerate()
        .map(|(j, p)| {
            if p.index as usize >= NUM_LANDMARKS {
                return Err(invalid(
                    format!("{at}[{j}].index"),
                    format!(
                        "{} is not a mesh landmark (0–{})",
                        p.index,
                        NUM_LANDMARKS - 1
                    ),
                ));
            }
            if std::mem::replace(&mut seen[p.index as usize], true) {
                return Err(invalid(
                    format!("{at}[{j}].index"),
                    format!("landmark {} given twice", p.index),
                ));
            }
            for (k, &v) in p.xy.iter().enumerate() {
                check_coord(|| format!("{at}[{j}].xy[{k}]"), v)?;
            }
            Ok(FeaturePoint {
                index: p.index as u16,
                xy: p.xy,
            })
        })
        .collect()
}

/// Writes format (a) for faces found in an image of `width × height` pixels: one landmark per
/// line, numbers in the shortest form that reads back to the same `f32`.
///
/// Refuses faces without exactly 468 landmarks or with numbers that are not finite (they
/// could not be read back).
pub fn write_landmarks(width: u32, height: u32, faces: &[Face]) -> Result<String, LandmarksError> {
    if faces.len() > MAX_FACES {
        return Err(invalid(
            "faces",
            format!("{} faces; the limit is {MAX_FACES}", faces.len()),
        ));
    }
    let mut s = String::with_capacity(256 + faces.len() * NUM_LANDMARKS * 40);
    // Writing into a String cannot fail; the `let _` keeps that out of the error type.
    let _ = write!(s, "{{\n  \"version\": {FORMAT_VERSION},\n  \"image\": {{\"width\": {width}, \"height\": {height}}},\n  \"faces\": [");
    for (i, f) in faces.iter().enumerate() {
        let at = format!("faces[{i}]");
        if f.landmarks.len() != NUM_LANDMARKS {
            return Err(invalid(
                format!("{at}.landmarks"),
                format!("has {} points, not {NUM_LANDMARKS}", f.landmarks.len()),
            ));
        }
        let all = f
            .bbox
            .iter()
            .chain(std::iter::once(&f.score))
            .chain(f.landmarks.iter().flatten());
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err(invalid(at, "holds a number that is not finite"));
        }
        let [x, y, w, h] = f.bbox;
        let _ = write!(
            s,
            "{}\n    {{\n      \"bbox\": [{x}, {y}, {w}, {h}],\n      \"score\": {},\n      \"landmarks\": [",
            if i == 0 { "" } else { "," },
            f.score
        );
        for (j, [px, py, pz]) in f.landmarks.iter().enumerate() {
            let _ = write!(
                s,
                "{}\n        [{px}, {py}, {pz}]",
                if j == 0 { "" } else { "," }
            );
        }
        s.push_str("\n      ]\n    }");
    }
    s.push_str("\n  ]\n}\n");
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn face(seed: f32) -> Face {
        Face {
            bbox: [10.5, 20.25, 100.0, 120.0],
            score: 0.875,
            landmarks: (0..NUM_LANDMARKS)
                .map(|i| [i as f32 * 0.37 + seed, -(i as f32) / 3.0, 1e-3 * i as f32])
                .collect(),
        }
    }

    #[test]
    fn mesh_round_trip_is_exact() {
        let faces = vec![face(0.1), face(7.0)];
        let s = write_landmarks(640, 480, &faces).unwrap();
        let back = parse_landmarks(s.as_bytes()).unwrap();
        assert_eq!(
            back,
            LandmarkInput::Mesh {
                width: 640,
                height: 480,
                faces
            }
        );
    }

    #[test]
    fn feature_points_single_and_multi() {
        let one = br#"{"version": 1, "points": [{"index": 33, "xy": [1.5, 2]}, {"index": 263, "xy": [30, 2]}]}"#;
        assert_eq!(
            parse_landmarks(one).unwrap(),
            LandmarkInput::Points {
                faces: vec![vec![
                    FeaturePoint {
                        index: 33,
                        xy: [1.5, 2.0]
                    },
                    FeaturePoint {
                        index: 263,
                        xy: [30.0, 2.0]
                    }
                ]]
            }
        );
        let two = br#"{"version": 1, "faces": [{"points": [{"index": 1, "xy": [1, 2]}]}, {"points": [{"index": 2, "xy": [3, 4]}]}]}"#;
        match parse_landmarks(two).unwrap() {
            LandmarkInput::Points { faces } => assert_eq!(faces.len(), 2),
            other => panic!("{other:?}"),
        }
    }

    fn err(s: &str) -> String {
        let e = parse_landmarks(s.as_bytes()).unwrap_err().to_string();
        assert!(!e.contains('\n'), "one line: {e}");
        e
    }

    #[test]
    fn errors_name_the_field() {
        assert!(err(r#"{"version": 2, "points": []}"#).contains("version"));
        assert!(
            err(r#"{"version": 1, "points": [{"index": 470, "xy": [1, 2]}]}"#)
                .contains("points[0].index")
        );
        assert!(err(
            r#"{"version": 1, "points": [{"index": 4, "xy": [1, 2]}, {"index": 4, "xy": [1, 2]}]}"#
        )
        .contains("points[1].index"));
        assert!(
            err(r#"{"version": 1, "points": [{"index": 4, "xy": [1, "a"]}]}"#)
                .contains("points[0].xy[1]")
        );
        assert!(
            err(r#"{"version": 1, "points": [{"index": 4, "xy": [1, 1e39]}]}"#)
                .contains("points[0].xy[1]")
        );
        assert!(
            err(r#"{"version": 1, "points": [{"indx": 4, "xy": [1, 2]}]}"#).contains("points[0]")
        );
        assert!(err(r#"{"version": 1}"#).contains("neither"));
        let mut f = face(0.0);
        f.landmarks.pop();
        assert!(write_landmarks(10, 10, &[f]).is_err());
        let short: Vec<&str> = vec!["[0, 0, 0]"; NUM_LANDMARKS - 1];
        let s = format!(
            r#"{{"version": 1, "image": {{"width": 1, "height": 1}}, "faces": [{{"bbox": [0,0,1,1], "score": 1, "landmarks": [{}]}}]}}"#,
            short.join(",")
        );
        assert!(err(&s).contains("faces[0].landmarks"), "{}", err(&s));
        let s = write_landmarks(10, 10, &[face(0.0)])
            .unwrap()
            .replace("\"score\": 0.875", "\"score\": 1.5");
        assert!(err(&s).contains("faces[0].score"));
        let s = write_landmarks(10, 10, &[face(0.0)])
            .unwrap()
            .replace("\"width\": 10", "\"width\": 0");
        assert!(err(&s).contains("image.width"));
        assert!(err("{\"version\": 1, \"points\": [] } x").contains("trailing"));
    }

    #[test]
    fn limits() {
        let big = vec![b' '; MAX_BYTES + 1];
        assert!(matches!(
            parse_landmarks(&big),
            Err(LandmarksError::TooLarge { .. })
        ));
        let face = r#"{"points": [{"index": 1, "xy": [1, 2]}]}"#;
        let many = format!(
            r#"{{"version": 1, "faces": [{}]}}"#,
            vec![face; MAX_FACES + 1].join(",")
        );
        assert!(err(&many).contains("more than 100"), "{}", err(&many));
        let ok = format!(
            r#"{{"version": 1, "faces": [{}]}}"#,
            vec![face; MAX_FACES].join(",")
        );
        assert!(parse_landmarks(ok.as_bytes()).is_ok());
        let long: Vec<String> = (0..NUM_LANDMARKS + 1)
            .map(|_| "[0, 0, 0]".to_string())
            .collect();
        let s = format!(
            r#"{{"version": 1, "image": {{"width": 1, "height": 1}}, "faces": [{{"bbox": [0,0,1,1], "score": 1, "landmarks": [{}]}}]}}"#,
            long.join(",")
        );
        assert!(err(&s).contains("more than 468"), "{}", err(&s));
    }
}
