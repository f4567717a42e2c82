//! The lighting file: a small versioned JSON format for a radiance environment map (the
//! coefficients of Wen, Liu & Huang eq. 16), parsed from a `&str` (reading the file, and
//! projecting the HDR maps it may name, is the caller's job: see `relight::lighting`).
//!
//! Three forms, exactly one per file (docs/lighting.md has the full reference):
//!
//! ```json
//! {"version": 1, "sh": [[0.9, 0.9, 0.9], [0, 0, 0], [0.5, 0.5, 0.5], [0, 0, 0],
//!                       [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]]}
//! {"version": 1, "lights": [
//!     {"type": "directional", "direction": [-1, 1, 1], "color": [1, 0.95, 0.9], "intensity": 0.8},
//!     {"type": "disc", "direction": [1, 0.2, 1], "radius_deg": 25, "intensity": 0.3},
//!     {"type": "ambient", "intensity": 0.1},
//!     {"type": "environment", "path": "studio.exr", "yaw_deg": 30, "intensity": 0.5}]}
//! {"version": 1, "environment": {"path": "studio.exr", "yaw_deg": 30, "intensity": 1.0}}
//! ```
//!
//! Refused, with one line naming the field: unknown fields, a missing or unknown `version`,
//! wrong array lengths, NaN or infinite values (e.g. `1e999`), negative colours or intensities,
//! zero directions, more than one form, files over [`MAX_FILE_BYTES`]. Parsing never panics
//! (a proptest feeds it random and mutated documents; `fuzz/fuzz_targets/lighting_json.rs`
//! fuzzes it).

use crate::basis::{ShRgb, SH_COUNT};
use crate::lights::{Light, LightError};
use serde::Deserialize;

/// The format version this crate reads and writes.
pub const VERSION: u64 = 1;
/// Largest lighting file accepted (a file with 1000 lights is about 100 KiB).
pub const MAX_FILE_BYTES: usize = 1 << 20;
/// Most lights in one file.
pub const MAX_LIGHTS: usize = 1024;
/// Longest environment path.
pub const MAX_PATH_CHARS: usize = 4096;

/// Why a lighting file was refused. `Display` is one line that names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct LightingFileError {
    /// Where: `version`, `sh[3]`, `lights[1].intensity`, … or `(document)` for the whole file.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

fn err(field: impl Into<String>, message: impl Into<String>) -> LightingFileError {
    LightingFileError {
        field: one_line(field.into()),
        message: one_line(message.into()),
    }
}

/// Escapes control characters (a JSON key or string may hold `\n`, which serde quotes back in
/// its messages), so an error is always one line. Shared by every JSON file reader of the
/// workspace (lighting files here, landmark files in `relight-face`).
pub fn one_line(s: String) -> String {
    if s.chars().any(char::is_control) {
        s.chars()
            .map(|c| {
                if c.is_control() {
                    c.escape_default().to_string()
                } else {
                    c.to_string()
                }
            })
            .collect()
    } else {
        s
    }
}

/// An HDR environment named by a lighting file; its path is as written in the file (relative
/// paths are relative to the lighting file's folder — resolving it is the caller's job).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentRef {
    /// The `.hdr` or `.exr` lat-long map.
    pub path: String,
    /// Rotation about the camera's +y axis, degrees (see [`crate::rotate`]).
    #[serde(default)]
    pub yaw_deg: f32,
    /// Multiplies the map's radiance.
    #[serde(default = "one")]
    pub intensity: f32,
}

/// One entry of a `lights` list.
#[derive(Debug, Clone, PartialEq)]
pub enum LightItem {
    /// A light with its coefficients known without IO.
    Light(Light),
    /// An HDR environment, to be projected by the caller.
    Environment(EnvironmentRef),
}

/// A parsed, validated lighting file.
#[derive(Debug, Clone, PartialEq)]
pub enum LightingFile {
    /// Coefficients in the project convention.
    Coefficients(ShRgb),
    /// A list of lights to sum.
    Lights(Vec<LightItem>),
    /// One environment map.
    Environment(EnvironmentRef),
}

fn one() -> f32 {
    1.0
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    #[allow(dead_code)]
    version: serde::de::IgnoredAny,
    #[serde(default)]
    sh: Option<[[f32; 3]; SH_COUNT]>,
    #[serde(default)]
    lights: Option<Vec<RawLight>>,
    #[serde(default)]
    environment: Option<EnvironmentRef>,
    /// What `relight light --json` adds (derived; ignored on input so its output reads back).
    #[serde(default)]
    #[allow(dead_code)]
    summary: Option<serde::de::IgnoredAny>,
}

/// One light as written. A flat struct rather than a tagged enum, because serde's tagged enums
/// buffer their content and lose the field path that errors must name; which fields each `type`
/// allows is checked by hand in [`parse`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLight {
    #[serde(rename = "type")]
    kind: String,
    direction: Option<[f32; 3]>,
    radius_deg: Option<f32>,
    color: Option<[f32; 3]>,
    intensity: Option<f32>,
    path: Option<String>,
    yaw_deg: Option<f32>,
}

/// Parses and validates a lighting file.
pub fn parse(text: &str) -> Result<LightingFile, LightingFileError> {
    if text.len() > MAX_FILE_BYTES {
        return Err(err(
            "(document)",
            format!(
                "{} bytes, more than the limit of {MAX_FILE_BYTES}",
                text.len()
            ),
        ));
    }
    // First only the version, skipping everything else unparsed, so that a later version's new
    // fields are reported as a version problem, not as unknown fields.
    #[derive(Deserialize)]
    struct VersionOnly {
        version: Option<serde_json::Value>,
    }
    let v: VersionOnly = serde_json::from_str(text)
        .map_err(|e| err("(document)", format!("not a lighting file: {e}")))?;
    match v.version {
        None => return Err(err("version", "missing (this relight reads version 1)")),
        Some(v) if v.as_u64() == Some(VERSION) => {}
        Some(v) => {
            return Err(err(
                "version",
                format!("unsupported version {v} (this relight reads version {VERSION})"),
            ))
        }
    }
    // Then the whole document, tracking the path so errors name the field. serde_json limits
    // nesting to 128 levels, so hostile depth cannot overflow the stack.
    let mut de = serde_json::Deserializer::from_str(text);
    let raw: Raw = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let field = if path == "." {
            "(document)".to_string()
        } else {
            path
        };
        err(field, e.into_inner().to_string())
    })?;
    de.end()
        .map_err(|e| err("(document)", format!("trailing characters: {e}")))?;
    let forms =
        raw.sh.is_some() as u8 + raw.lights.is_some() as u8 + raw.environment.is_some() as u8;
    if forms != 1 {
        return Err(err(
            "(document)",
            format!("expected exactly one of \"sh\", \"lights\", \"environment\", found {forms}"),
        ));
    }
    if let Some(sh) = raw.sh {
        for (i, c) in sh.iter().enumerate() {
            for (ch, v) in c.iter().enumerate() {
                if !v.is_finite() {
                    return Err(err(
                        format!("sh[{i}][{ch}]"),
                        format!("{v} is not a finite number"),
                    ));
                }
            }
        }
        return Ok(LightingFile::Coefficients(ShRgb(sh)));
    }
    if let Some(env) = raw.environment {
        check_env(&env, "environment")?;
        return Ok(LightingFile::Environment(env));
    }
    let lights = raw.lights.unwrap_or_default();
    if lights.is_empty() {
        return Err(err("lights", "empty list (give at least one light)"));
    }
    if lights.len() > MAX_LIGHTS {
        return Err(err(
            "lights",
            format!(
                "{} lights, more than the limit of {MAX_LIGHTS}",
                lights.len()
            ),
        ));
    }
    let mut items = Vec::with_capacity(lights.len());
    for (k, l) in lights.into_iter().enumerate() {
        let at = |f: &str| format!("lights[{k}].{f}");
        // Fields each type accepts besides `type`; anything else present is refused by name.
        let allowed: &[&str] = match l.kind.as_str() {
            "directional" => &["direction", "color", "intensity"],
            "disc" => &["direction", "radius_deg", "color", "intensity"],
            "ambient" => &["color", "intensity"],
            "environment" => &["path", "yaw_deg", "intensity"],
            other => {
                return Err(err(
                    at("type"),
                    format!(
                        "unknown light type {other:?} (expected directional, disc, ambient or environment)"
                    ),
                ))
            }
        };
        let present = [
            ("direction", l.direction.is_some()),
            ("radius_deg", l.radius_deg.is_some()),
            ("color", l.color.is_some()),
            ("intensity", l.intensity.is_some()),
            ("path", l.path.is_some()),
            ("yaw_deg", l.yaw_deg.is_some()),
        ];
        if let Some((f, _)) = present.iter().find(|(f, p)| *p && !allowed.contains(f)) {
            return Err(err(at(f), format!("not a field of a {} light", l.kind)));
        }
        let color = l.color.unwrap_or([1.0; 3]);
        let intensity = l.intensity.unwrap_or(1.0);
        let need = |v: Option<[f32; 3]>, f: &str| v.ok_or_else(|| err(at(f), "missing"));
        let item = match l.kind.as_str() {
            "environment" => {
                let env = EnvironmentRef {
                    path: l.path.ok_or_else(|| err(at("path"), "missing"))?,
                    yaw_deg: l.yaw_deg.unwrap_or(0.0),
                    intensity,
                };
                check_env(&env, &format!("lights[{k}]"))?;
                LightItem::Environment(env)
            }
            "directional" => LightItem::Light(Light::Directional {
                direction: need(l.direction, "direction")?,
                color,
                intensity,
            }),
            "disc" => LightItem::Light(Light::Disc {
                direction: need(l.direction, "direction")?,
                radius_deg: l
                    .radius_deg
                    .ok_or_else(|| err(at("radius_deg"), "missing"))?,
                color,
                intensity,
            }),
            _ => LightItem::Light(Light::Ambient { color, intensity }),
        };
        if let LightItem::Light(light) = &item {
            light.to_sh().map_err(|e| {
                let field = match e {
                    LightError::BadDirection(_) => at("direction"),
                    LightError::BadRadius(_) => at("radius_deg"),
                    LightError::BadValue { what, .. } => at(what),
                };
                err(field, e.to_string())
            })?;
        }
        items.push(item);
    }
    Ok(LightingFile::Lights(items))
}

fn check_env(env: &EnvironmentRef, at: &str) -> Result<(), LightingFileError> {
    if env.path.is_empty() {
        return Err(err(format!("{at}.path"), "empty path"));
    }
    if env.path.chars().count() > MAX_PATH_CHARS || env.path.contains('\0') {
        return Err(err(
            format!("{at}.path"),
            "not a usable path (too long or contains NUL)",
        ));
    }
    if !env.yaw_deg.is_finite() {
        return Err(err(
            format!("{at}.yaw_deg"),
            format!("{} is not a finite number", env.yaw_deg),
        ));
    }
    if !(env.intensity.is_finite() && env.intensity >= 0.0) {
        return Err(err(
            format!("{at}.intensity"),
            format!("must be finite and ≥ 0, got {}", env.intensity),
        ));
    }
    Ok(())
}

impl LightingFile {
    /// The environments this file names, in order (for the caller to load).
    pub fn environments(&self) -> Vec<&EnvironmentRef> {
        match self {
            LightingFile::Coefficients(_) => vec![],
            LightingFile::Environment(e) => vec![e],
            LightingFile::Lights(items) => items
                .iter()
                .filter_map(|i| match i {
                    LightItem::Environment(e) => Some(e),
                    LightItem::Light(_) => None,
                })
                .collect(),
        }
    }

    /// The coefficients, asking `environment` for the radiance coefficients of each HDR map
    /// (already rotated by its yaw and scaled by its intensity).
    pub fn resolve<E>(
        &self,
        mut environment: impl FnMut(&EnvironmentRef) -> Result<ShRgb, E>,
    ) -> Result<ShRgb, E> {
        match self {
            LightingFile::Coefficients(sh) => Ok(*sh),
            LightingFile::Environment(e) => environment(e),
            LightingFile::Lights(items) => {
                let mut acc = ShRgb::ZERO;
                for item in items {
                    let sh = match item {
                        // Validated in `parse`, so `to_sh` cannot fail here; ZERO keeps it total.
                        LightItem::Light(l) => l.to_sh().unwrap_or(ShRgb::ZERO),
                        LightItem::Environment(e) => environment(e)?,
                    };
                    acc = acc.add(&sh);
                }
                Ok(acc)
            }
        }
    }
}

/// The canonical JSON of a coefficient set: `{"version": 1, "sh": [[r, g, b] × 9]}`, one
/// coefficient per line; `summary` adds the derived fields of `relight light --json` (ignored when
/// read back).
pub fn to_json(sh: &ShRgb, summary: Option<&serde_json::Value>) -> String {
    let mut s = String::from("{\n  \"version\": 1,\n  \"sh\": [\n");
    for (i, c) in sh.0.iter().enumerate() {
        let sep = if i + 1 < SH_COUNT { "," } else { "" };
        s.push_str(&format!(
            "    [{}, {}, {}]{sep}\n",
            num(c[0]),
            num(c[1]),
            num(c[2])
        ));
    }
    s.push_str("  ]");
    if let Some(v) = summary {
        let body = serde_json::to_string(v).unwrap_or_else(|_| "null".into());
        s.push_str(&format!(",\n  \"summary\": {body}"));
    }
    s.push_str("\n}\n");
    s
}

/// A finite f32 in the shortest form that reads back to the same value (non-finite as 0: the
/// caller validated it).
fn num(v: f32) -> String {
    if v.is_finite() {
        let s = format!("{v}");
        if s.contains('.') || s.contains('e') {
            s
        } else {
            format!("{s}.0")
        }
    } else {
        "0.0".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(text: &str) -> String {
        parse(text).unwrap_err().field
    }

    #[test]
    fn the_three_forms_parse() {
        let sh = r#"{"version": 1, "sh": [[1,1,1],[0,0,0],[0.5,0.5,0.5],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0]]}"#;
        assert!(matches!(parse(sh).unwrap(), LightingFile::Coefficients(_)));
        let lights = r#"{"version":1,"lights":[{"type":"directional","direction":[0,0,1]},
            {"type":"disc","direction":[1,0,0],"radius_deg":20,"color":[1,0.5,0.2],"intensity":2},
            {"type":"ambient","intensity":0.1},{"type":"environment","path":"a.exr","yaw_deg":30}]}"#;
        let f = parse(lights).unwrap();
        assert_eq!(f.environments().len(), 1);
        assert_eq!(f.environments()[0].intensity, 1.0);
        let env = r#"{"version":1,"environment":{"path":"x.hdr","yaw_deg":-45,"intensity":0.5}}"#;
        assert!(matches!(parse(env).unwrap(), LightingFile::Environment(_)));
    }

    #[test]
    fn errors_name_the_field() {
        assert_eq!(field(r#"{"sh": []}"#), "version");
        assert_eq!(field(r#"{"version": 2, "sh": []}"#), "version");
        assert_eq!(field(r#"{"version": "1", "sh": []}"#), "version");
        assert_eq!(field(r#"{"version": 1, "sh": [[1,1,1]]}"#), "sh");
        assert_eq!(
            field(
                r#"{"version": 1, "sh": [[1,1,1],[1,1],[1,1,1],[1,1,1],[1,1,1],[1,1,1],[1,1,1],[1,1,1],[1,1,1]]}"#
            ),
            "sh[1]"
        );
        assert_eq!(
            field(
                r#"{"version": 1, "sh": [[1,1,1],[1,1,1],[1,1e999,1],[1,1,1],[1,1,1],[1,1,1],[1,1,1],[1,1,1],[1,1,1]]}"#
            ),
            "sh[2][1]"
        );
        assert_eq!(field(r#"{"version": 1, "shh": []}"#), "shh");
        assert_eq!(
            field(r#"{"version":1,"lights":[{"type":"ambient","intensity":1,"colour":[1,1,1]}]}"#),
            "lights[0].colour"
        );
        assert_eq!(
            field(
                r#"{"version":1,"lights":[{"type":"ambient"},{"type":"directional","direction":[0,0,0]}]}"#
            ),
            "lights[1].direction"
        );
        assert_eq!(
            field(
                r#"{"version":1,"lights":[{"type":"disc","direction":[0,0,1],"radius_deg":-3}]}"#
            ),
            "lights[0].radius_deg"
        );
        assert_eq!(
            field(r#"{"version":1,"lights":[{"type":"ambient","intensity":-1}]}"#),
            "lights[0].intensity"
        );
        assert_eq!(
            field(r#"{"version":1,"lights":[{"type":"laser"}]}"#),
            "lights[0].type"
        );
        assert_eq!(
            field(r#"{"version":1,"lights":[{"intensity":1}]}"#),
            "lights[0]"
        );
        assert_eq!(
            field(r#"{"version":1,"lights":[{"type":"ambient","direction":[0,0,1]}]}"#),
            "lights[0].direction"
        );
        assert_eq!(
            field(r#"{"version":1,"lights":[{"type":"disc","direction":[0,0,1]}]}"#),
            "lights[0].radius_deg"
        );
        assert_eq!(
            field(r#"{"version":1,"lights":[{"type":"directional","direction":[0,1]}]}"#),
            "lights[0].direction"
        );
        assert_eq!(field(r#"{"version":1,"lights":[]}"#), "lights");
        assert_eq!(
            field(r#"{"version":1,"environment":{"path":"a.exr","yaw_deg":1e999}}"#),
            "environment.yaw_deg"
        );
        assert_eq!(
            field(r#"{"version":1,"environment":{"path":"a.exr"},"lights":[{"type":"ambient"}]}"#),
            "(document)"
        );
        assert_eq!(field("[1, 2]"), "(document)");
        assert_eq!(field("{"), "(document)");
        for e in [
            parse("{").unwrap_err(),
            parse(r#"{"version":1,"sh":[[1,1,1]]}"#).unwrap_err(),
        ] {
            assert!(!e.to_string().contains('\n'), "{e}");
        }
    }

    #[test]
    fn canonical_json_reads_back_exactly() {
        let mut sh = ShRgb::ZERO;
        for (i, c) in sh.0.iter_mut().enumerate() {
            *c = [0.1 * i as f32, -1.0 / 3.0, 1e-7 * i as f32];
        }
        let summary = serde_json::json!({"direction": [0, 0, 1]});
        let text = to_json(&sh, Some(&summary));
        assert_eq!(parse(&text).unwrap(), LightingFile::Coefficients(sh));
    }
}
