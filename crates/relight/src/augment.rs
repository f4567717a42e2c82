//! Lighting augmentation for training data: a reproducible random target map E′ per photo and
//! variant, for the ratio image I′ = I · E′(n)/E(n) (eq. 8 and 13). The distribution is the one
//! `relight batch --augment` documents:
//!
//! * with environments given, half of the variants use one of them (an `.hdr`/`.exr` or
//!   lighting file), turned about the vertical axis by a yaw drawn uniformly in [0, 360)°;
//! * the others use a key light from azimuth U(−80, 80)° and elevation U(−15, 60)°, a disc of
//!   radius U(5, 40)° with colour temperature U(2700, 7500) K, a fill light from the other side
//!   at U(0, 0.5) of the key, and ambient U(0.05, 0.35) of the key;
//! * every variant keeps the face's mean brightness ([`Intensity::Auto`]), times a gain
//!   exp(U(−0.35, 0.35)).
//!
//! A variant depends only on the seed, the photo's name (its relative path) and the variant
//! number, so a batch split over many machines draws the same lights as one machine would.

use std::path::PathBuf;

use rand::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;
use relight_sh::lights::{blackbody_rgb, sum_lights, Light};
use relight_sh::ShRgb;

use crate::target::{self, Intensity, Rotation};
use crate::{Error, FaceAnalysis, Result};

/// The 64-bit FNV-1a hash of `bytes`: the key of a photo's name, for augmentation and for
/// `relight batch --shard` (the same on every machine).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// What augmentation draws from.
#[derive(Clone, Debug, Default)]
pub struct Augment {
    /// The seed; the same seed, photo name and variant give the same light.
    pub seed: u64,
    /// Environments (`.hdr`, `.exr` or lighting files) that half of the variants use; empty:
    /// every variant uses random lights.
    pub environments: Vec<PathBuf>,
}

impl Augment {
    /// The target map of variant `variant` of the face `face` in the photo named `name` (its
    /// relative path, as bytes).
    pub fn target(&self, face: &FaceAnalysis, name: &[u8], variant: usize) -> Result<ShRgb> {
        let key = fnv1a(name) ^ self.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let mut rng = ChaCha8Rng::seed_from_u64(key.wrapping_add(variant as u64));
        let gain = rng.random_range(-0.35f32..0.35).exp();
        let light = if !self.environments.is_empty() && rng.random_bool(0.5) {
            let env = &self.environments[rng.random_range(0..self.environments.len())];
            let yaw = rng.random_range(0.0f32..360.0);
            let sh = crate::lighting::load_lighting(env)?;
            target::turned(&sh, Rotation::new(yaw, 0.0, 0.0)?)
        } else {
            random_lights(&mut rng)?
        };
        Ok(target::applied(face, &light, Intensity::Auto).scale(gain))
    }
}

/// A key light, a fill light and ambient, drawn from the distribution in the module doc.
fn random_lights(rng: &mut ChaCha8Rng) -> Result<ShRgb> {
    let dir = |az: f32, el: f32| {
        let (az, el) = (az.to_radians(), el.to_radians());
        [el.cos() * az.sin(), el.sin(), el.cos() * az.cos()]
    };
    let az = rng.random_range(-80.0f32..80.0);
    let el = rng.random_range(-15.0f32..60.0);
    let radius = rng.random_range(5.0f32..40.0);
    let color = blackbody_rgb(rng.random_range(2700.0f32..7500.0));
    let fill = rng.random_range(0.0f32..0.5);
    let ambient = rng.random_range(0.05f32..0.35);
    let lights = [
        Light::Disc {
            direction: dir(az, el),
            radius_deg: radius,
            color,
            intensity: 1.0,
        },
        Light::Directional {
            direction: dir(-az * 0.8, el * 0.5),
            color: [1.0; 3],
            intensity: fill,
        },
        Light::Ambient {
            color: [1.0; 3],
            intensity: ambient,
        },
    ];
    sum_lights(&lights).map_err(|e| Error::Invalid(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_the_published_vectors() {
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn random_lights_are_reproducible_and_vary() {
        let a = random_lights(&mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        let b = random_lights(&mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        let c = random_lights(&mut ChaCha8Rng::seed_from_u64(8)).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        // Light a face can see: the DC term is positive.
        assert!(a.0[0].iter().all(|&v| v > 0.0));
    }
}
