//! # relight-sh: the language of light
//!
//! Everything relight says about light, it says with 9 numbers per colour channel: the real
//! spherical-harmonic coefficients (l ≤ 2) of a **radiance environment map**, the function
//! `I(n)` that tells how bright a white diffuse surface with normal `n` looks (Wen, Liu & Huang,
//! "Face Relighting with Radiance Environment Maps", eq. 16). This crate is that language: the
//! basis, the Lambert kernel, rotation, lights, HDR projection, lighting files, the lit sphere and
//! plausibility checks. It is pure math: no file, network or terminal IO.
//!
//! ## The convention (used everywhere in relight)
//! * Coefficients are ordered (0,0), (1,−1), (1,0), (1,1), (2,−2), (2,−1), (2,0), (2,1), (2,2),
//!   with the basis constants of Ramamoorthi & Hanrahan (2001): `Y00 = 0.282095`,
//!   `Y1m = 0.488603·(y, z, x)`, `Y2,−2/−1/1 = 1.092548·(xy, yz, xz)`, `Y20 = 0.315392·(3z² − 1)`,
//!   `Y22 = 0.546274·(x² − y²)`.
//! * Directions are in the **camera frame**: x to the image's right, y up, z toward the viewer.
//! * A [`ShRgb`] holds radiance-map coefficients `c_lm = ρ Â_l L_lm` — albedo and the Lambert
//!   kernel folded in — in linear intensity where 1.0 is the photo's white: `I(n) = Σ c_lm Y_lm(n)`.
//!   [`lambert`] converts to and from the lighting `L_lm` and the irradiance `E_lm`.
//!
//! ## A tour
//! Build a lighting from lights a person can think in, look at it, turn it, check it:
//!
//! ```
//! use relight_sh::{lights::Light, rotate::{rotate, Rotation}, ShRgb};
//!
//! // A warm key light from the upper left, a little fill from everywhere.
//! let key = Light::Disc { direction: [-1.0, 1.0, 1.0], radius_deg: 20.0,
//!                         color: [1.0, 0.9, 0.8], intensity: 0.9 };
//! let fill = Light::Ambient { color: [1.0; 3], intensity: 0.15 };
//! let sh: ShRgb = relight_sh::lights::sum_lights(&[key, fill]).unwrap();
//!
//! // A face pixel whose normal points at the camera:
//! let front = sh.eval([0.0, 0.0, 1.0]);
//! assert!(front[0] > 0.5);
//!
//! // What a person would say about it:
//! let s = relight_sh::lights::summarize(&sh);
//! let d = s.direction.unwrap();
//! assert!(d[0] < 0.0 && d[1] > 0.0, "from the upper left");
//!
//! // Turn the environment 90° to the right (yaw about +y): the key light moves to the right.
//! let turned = rotate(&sh, &Rotation::yaw(90.0));
//! assert!(relight_sh::lights::summarize(&turned).direction.unwrap()[0] > 0.0);
//!
//! // Millions of normals at once (a face's normal map), in parallel:
//! let normals = vec![[0.0, 0.0, 1.0]; 1000];
//! let mut out = vec![[0.0; 3]; 1000];
//! relight_sh::eval::eval_batch(&sh, &normals, &mut out);
//! assert!((out[0][0] - front[0]).abs() < 1e-5);
//!
//! // Light is never negative: measure it and repair an edit that broke it.
//! let mut edited = sh;
//! edited.0[3][0] += 2.0;
//! assert!(!relight_sh::plausible::check_nonnegative(&edited).is_nonnegative(0.0));
//! let fixed = relight_sh::plausible::nearest_nonnegative(&edited);
//! assert!(relight_sh::plausible::check_nonnegative(&fixed).is_nonnegative(0.0));
//!
//! // Draw it as the paper's lit sphere (an sRGB buffer; relight-photo writes files).
//! let pic = relight_sh::sphere::sphere_picture(&sh, 64, Default::default(), relight_photo::srgb_encode).unwrap();
//! assert_eq!(pic.pixels.len(), 64 * 64);
//! ```
//!
//! And from files (the caller reads the text; `relight::lighting` does it for you):
//!
//! ```
//! let text = r#"{"version": 1, "lights": [
//!     {"type": "directional", "direction": [0, 1, 1], "intensity": 0.8},
//!     {"type": "ambient", "intensity": 0.2}]}"#;
//! let file = relight_sh::json::parse(text).unwrap();
//! let sh = file.resolve(|_env| -> Result<_, ()> { unreachable!("no HDR in this file") }).unwrap();
//! println!("{}", relight_sh::json::to_json(&sh, None));
//!
//! // Errors are one line and name the field:
//! let e = relight_sh::json::parse(r#"{"version": 1, "sh": [[1, 1, 1]]}"#).unwrap_err();
//! assert_eq!(e.field, "sh");
//! ```
//!
//! ## Modules, in the order the data flows
//! [`basis`](mod@basis) (Y_lm, eq. 14) → [`lambert`] (Â_l, eq. 15–16, the quadratic form) → [`eval`]
//! (batched eq. 16) → [`rotate`] (§3.2, eq. 8) → [`project`] (HDR lat-long maps) → [`lights`]
//! (lights and their inverse) → [`json`] (lighting files) → [`sphere`] (Fig. 5's insets) →
//! [`plausible`] (non-negative light).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod basis;
pub mod eval;
pub mod grid;
pub mod json;
pub mod lambert;
pub mod lights;
pub mod linalg;
pub mod plausible;
pub mod project;
pub mod rotate;
pub mod simd;
pub mod sphere;

pub use basis::{basis, ShRgb, SH_COUNT};
