//! The target radiance environment map E′ of each face: what the ratio image I′ = I · E′(n)/E(n)
//! (eq. 8 and 13) relights toward. Rotating the estimated map (eq. 8, §6), another face's map
//! (eq. 13), a lighting file or HDR environment, or edits made in terms a person thinks in
//! (the paper's §7 "interactive lighting editing" by changing the coefficients).
//!
//! Brightness and colour are measured over the face's own skin pixels ([`FaceAnalysis::mean_under`]),
//! so "keep the brightness" means the relit face has the same mean intensity as before.

use std::str::FromStr;

use relight_envmap::Estimate;
use relight_sh::lights::Light;
use relight_sh::ShRgb;

use crate::{Error, FaceAnalysis, Result};

/// A rotation of the environment in degrees, in the lighting core's convention
/// (`relight_sh::rotate`): yaw about +y (a frontal light moves toward the image's right for
/// positive yaw), pitch about +x (a frontal light moves down), roll about +z (counter-clockwise
/// as the viewer sees it); applied roll, then pitch, then yaw.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Rotation {
    /// Degrees about the camera's vertical axis.
    pub yaw: f32,
    /// Degrees about the camera's horizontal axis.
    pub pitch: f32,
    /// Degrees about the viewing axis.
    pub roll: f32,
}

impl Rotation {
    /// A rotation; `Err` for angles that are not finite.
    pub fn new(yaw: f32, pitch: f32, roll: f32) -> Result<Rotation> {
        if ![yaw, pitch, roll].iter().all(|a| a.is_finite()) {
            return Err(Error::Invalid(format!(
                "rotation angles must be finite numbers (got {yaw}, {pitch}, {roll})"
            )));
        }
        Ok(Rotation { yaw, pitch, roll })
    }

    /// A direction `v` turned by this rotation, as [`turned`] turns a map: a light from `v`
    /// comes from `rotation.turn(v)` after it.
    pub fn turn(self, v: [f32; 3]) -> [f32; 3] {
        self.sh().apply(v)
    }

    fn sh(self) -> relight_sh::rotate::Rotation {
        relight_sh::rotate::Rotation::from_yaw_pitch_roll(
            f64::from(self.yaw),
            f64::from(self.pitch),
            f64::from(self.roll),
        )
        .expect("angles checked finite")
    }
}

impl FromStr for Rotation {
    type Err = String;
    /// `YAW[,PITCH[,ROLL]]` in degrees.
    fn from_str(s: &str) -> std::result::Result<Rotation, String> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        if parts.is_empty() || parts.len() > 3 {
            return Err(format!("`{s}`: expected YAW[,PITCH[,ROLL]] in degrees"));
        }
        let mut v = [0.0f32; 3];
        for (i, p) in parts.iter().enumerate() {
            v[i] = p
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{p}` is not a number of degrees"))?;
        }
        Ok(Rotation {
            yaw: v[0],
            pitch: v[1],
            roll: v[2],
        })
    }
}

/// The estimated map rotated (eq. 8). The back assumption was already applied by the estimate
/// (§6), so light that rotates in from behind the face is what that assumption says.
pub fn rotated(estimate: &Estimate, rotation: Rotation) -> ShRgb {
    turned(&estimate.sh, rotation)
}

/// Any map turned by `rotation` (the rotation of eq. 8 applied to coefficients).
pub fn turned(sh: &ShRgb, rotation: Rotation) -> ShRgb {
    relight_sh::rotate::rotate(sh, &rotation.sh())
}

/// What a relit face keeps of its own appearance when its light comes from elsewhere.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Keep {
    /// Keep the face's mean colour (per channel mean over skin).
    pub colour: bool,
    /// Keep the face's mean brightness (mean over channels and skin).
    pub brightness: bool,
}

/// Rescales `target` so that, over `face`'s skin, its mean keeps what `keep` asks of the face's
/// current map. Keeping the colour keeps each channel's mean (and so the brightness too).
pub fn keep(face: &FaceAnalysis, target: &ShRgb, keep: Keep) -> ShRgb {
    if !keep.colour && !keep.brightness {
        return *target;
    }
    let now = face.mean_under(&face.estimate.sh);
    let then = face.mean_under(target);
    if keep.colour {
        let k: [f32; 3] = std::array::from_fn(|c| {
            if then[c] > 1e-8 {
                now[c] / then[c]
            } else {
                1.0
            }
        });
        target.scale_rgb(k)
    } else {
        let (a, b) = (now.iter().sum::<f32>(), then.iter().sum::<f32>());
        target.scale(if b > 1e-8 { a / b } else { 1.0 })
    }
}

/// The light of another face (eq. 13), optionally keeping this face's colour and brightness
/// (the paper's caveat: eq. 13 assumes the two people have similar skin albedo).
pub fn transferred(face: &FaceAnalysis, reference: &ShRgb, k: Keep) -> ShRgb {
    keep(face, reference, k)
}

/// How bright an applied lighting is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Intensity {
    /// Scaled so the face keeps its mean brightness.
    Auto,
    /// The lighting's coefficients (tinted by the face's skin colour) times this factor.
    Value(f32),
}

impl FromStr for Intensity {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Intensity, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Intensity::Auto);
        }
        s.parse::<f32>()
            .ok()
            .and_then(|v| Intensity::value(v).ok())
            .ok_or_else(|| format!("`{s}`: expected `auto` or a non-negative number"))
    }
}

impl Intensity {
    /// [`Intensity::Value`], refusing a factor that is not finite or is negative.
    pub fn value(v: f32) -> std::result::Result<Intensity, String> {
        if v.is_finite() && v >= 0.0 {
            Ok(Intensity::Value(v))
        } else {
            Err(format!(
                "intensity {v}: expected `auto` or a non-negative number"
            ))
        }
    }
}

/// The face's skin colour as a tint with mean 1: the face's mean colour under its own map.
/// A lighting file describes light, not skin; the estimated map is light × albedo (eq. 16), so
/// a target for the ratio must carry the albedo too, or a white light would turn reddish skin
/// cyan. Assuming the photo's own light was about white, the face's mean colour is its albedo's.
fn skin_tint(face: &FaceAnalysis) -> [f32; 3] {
    let m = face.mean_under(&face.estimate.sh);
    let mean = (m[0] + m[1] + m[2]) / 3.0;
    if mean > 1e-8 {
        [m[0] / mean, m[1] / mean, m[2] / mean]
    } else {
        [1.0; 3]
    }
}

/// A lighting (coefficients of light in photo units, as resolved by [`crate::lighting`]) as the
/// target of `face`: tinted by the face's skin colour, then scaled by `intensity`.
pub fn applied(face: &FaceAnalysis, light: &ShRgb, intensity: Intensity) -> ShRgb {
    let tinted = light.scale_rgb(skin_tint(face));
    match intensity {
        Intensity::Auto => keep(
            face,
            &tinted,
            Keep {
                colour: false,
                brightness: true,
            },
        ),
        Intensity::Value(v) => tinted.scale(v),
    }
}

/// A directional light to add: `DIR:COLOR:INTENSITY`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AddLight {
    /// The direction the light comes from (camera frame; normalized).
    pub direction: [f32; 3],
    /// Its colour (linear RGB; 1 = white).
    pub colour: [f32; 3],
    /// Its strength: 1 adds, on the normal facing it, the face's current mean brightness.
    pub intensity: f32,
}

impl FromStr for AddLight {
    type Err = String;
    /// `x,y,z:COLOR:INTENSITY`, COLOR a name (white, warm, cool, red, green, blue) or `#rrggbb`.
    fn from_str(s: &str) -> std::result::Result<AddLight, String> {
        let parts: Vec<&str> = s.split(':').collect();
        if parts.len() != 3 {
            return Err(format!(
                "`{s}`: expected DIR:COLOR:INTENSITY, e.g. -1,0.3,1:white:0.8"
            ));
        }
        let d: Vec<f32> = parts[0]
            .split(',')
            .map(|v| {
                v.trim()
                    .parse::<f32>()
                    .map_err(|_| format!("`{v}` is not a number"))
            })
            .collect::<std::result::Result<_, _>>()?;
        if d.len() != 3 || !d.iter().all(|v| v.is_finite()) {
            return Err(format!("`{}`: DIR must be three numbers x,y,z", parts[0]));
        }
        let colour = parse_colour(parts[1])?;
        let intensity = parts[2]
            .trim()
            .parse::<f32>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("`{}`: INTENSITY must be a number", parts[2]))?;
        AddLight::new([d[0], d[1], d[2]], colour, intensity).map_err(|e| format!("`{s}`: {e}"))
    }
}

impl AddLight {
    /// A light from `direction` (any length but zero; normalized here), of linear RGB `colour`
    /// (each channel finite and ≥ 0) and `intensity` (finite).
    pub fn new(
        direction: [f32; 3],
        colour: [f32; 3],
        intensity: f32,
    ) -> std::result::Result<AddLight, String> {
        let d = direction;
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if !len.is_finite() || len < 1e-6 {
            return Err("the direction must be three finite numbers, not all zero".to_string());
        }
        if !colour.iter().all(|c| c.is_finite() && *c >= 0.0) {
            return Err("the colour must be three finite numbers ≥ 0".to_string());
        }
        if !intensity.is_finite() {
            return Err("the intensity must be a finite number".to_string());
        }
        Ok(AddLight {
            direction: [d[0] / len, d[1] / len, d[2] / len],
            colour,
            intensity,
        })
    }

    /// A colour as `--add-light` reads it: white, warm, cool, red, green, blue or `#rrggbb`
    /// (sRGB, returned as linear RGB).
    pub fn colour(s: &str) -> std::result::Result<[f32; 3], String> {
        parse_colour(s)
    }
}

fn parse_colour(s: &str) -> std::result::Result<[f32; 3], String> {
    let s = s.trim();
    let named = match s.to_ascii_lowercase().as_str() {
        "white" => Some([1.0, 1.0, 1.0]),
        "warm" => Some([1.0, 0.85, 0.65]),
        "cool" => Some([0.75, 0.87, 1.0]),
        "red" => Some([1.0, 0.0, 0.0]),
        "green" => Some([0.0, 1.0, 0.0]),
        "blue" => Some([0.0, 0.0, 1.0]),
        _ => None,
    };
    if let Some(c) = named {
        return Ok(c);
    }
    let hex = s.strip_prefix('#').unwrap_or("");
    if hex.len() == 6 && hex.chars().all(|c| c.is_ascii_hexdigit()) {
        let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).expect("hex checked");
        // #rrggbb is an sRGB colour as people pick it; light adds in linear intensity.
        let lin = |b: u8| {
            let v = f32::from(b) / 255.0;
            if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        };
        return Ok([lin(byte(0)), lin(byte(2)), lin(byte(4))]);
    }
    Err(format!(
        "`{s}`: COLOR must be white, warm, cool, red, green, blue or #rrggbb"
    ))
}

/// Edits applied to an estimated map, in this order: rotation, warmth, ambient, added lights.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Edit {
    /// Lights to add.
    pub add_lights: Vec<AddLight>,
    /// Uniform light to add (negative removes), in units of the face's mean brightness.
    pub ambient: Option<f32>,
    /// Warm (> 0) or cool (< 0) the light, in mired (`relight_sh::lights::warmth`; +40 is about
    /// a photographer's 1/4 CTO gel).
    pub warmth: Option<f32>,
    /// Rotate the environment first.
    pub rotation: Option<Rotation>,
}

/// The face's map after `edit`. Units follow the face (see [`AddLight::intensity`]), so the
/// same edit looks the same on a dark and a bright photo.
pub fn edited(face: &FaceAnalysis, edit: &Edit) -> ShRgb {
    let mut sh = face.estimate.sh;
    if let Some(r) = edit.rotation {
        sh = rotated(&face.estimate, r);
    }
    if let Some(k) = edit.warmth {
        sh = relight_sh::lights::warmth(&sh, k);
    }
    let now = face.mean_under(&face.estimate.sh);
    let level = (now[0] + now[1] + now[2]) / 3.0;
    let tint = skin_tint(face);
    if let Some(a) = edit.ambient {
        // A constant map adds `a · level · tint` at every normal: c00 = value / Y00.
        let mut amb = ShRgb::ZERO;
        for (c, t) in amb.0[0].iter_mut().zip(tint) {
            *c = a * level * t / relight_sh::basis::C00;
        }
        sh = sh.add(&amb);
    }
    for l in &edit.add_lights {
        let unit = Light::Directional {
            direction: l.direction,
            color: [1.0; 3],
            intensity: 1.0,
        }
        .to_sh()
        .expect("direction checked when parsed");
        // Normalize so the light adds `intensity · level` at the normal facing it (the l ≤ 2
        // truncation would otherwise show 17/16 of it). Negative intensities remove light.
        let peak = unit.eval(l.direction)[0].max(1e-6);
        let k = l.intensity * level / peak;
        let c = [
            k * l.colour[0] * tint[0],
            k * l.colour[1] * tint[1],
            k * l.colour[2] * tint[2],
        ];
        sh = sh.add(&unit.scale_rgb(c));
    }
    sh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_lights_and_rotations() {
        let l: AddLight = "-1,0,0:white:0.5".parse().unwrap();
        assert_eq!(l.direction, [-1.0, 0.0, 0.0]);
        assert_eq!(l.intensity, 0.5);
        let l: AddLight = "0,0,2:#ff0000:1".parse().unwrap();
        assert_eq!(l.direction, [0.0, 0.0, 1.0]);
        assert!((l.colour[0] - 1.0).abs() < 1e-6 && l.colour[1] == 0.0);
        assert!("0,0,0:white:1".parse::<AddLight>().is_err());
        assert!("1,0:white:1".parse::<AddLight>().is_err());
        assert!("1,0,0:mauve:1".parse::<AddLight>().is_err());
        assert!("1,0,0:white:x".parse::<AddLight>().is_err());
        let r: Rotation = "20,-5".parse().unwrap();
        assert_eq!(
            r,
            Rotation {
                yaw: 20.0,
                pitch: -5.0,
                roll: 0.0
            }
        );
        assert!("a".parse::<Rotation>().is_err());
        assert!("1,2,3,4".parse::<Rotation>().is_err());
        assert_eq!("auto".parse::<Intensity>().unwrap(), Intensity::Auto);
        assert_eq!("1.5".parse::<Intensity>().unwrap(), Intensity::Value(1.5));
        assert!("-1".parse::<Intensity>().is_err());
    }
}
