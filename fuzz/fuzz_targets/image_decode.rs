//! Fuzz target: `relight_photo::decode` on arbitrary bytes (every format it reads), then the
//! radiometric round trip of §6 and an encode in the photo's own format, so a decoded-but-odd
//! image (zero alpha, 16-bit grey, float with NaN) cannot panic the later stages either.
//! Run: `cargo +nightly fuzz run image_decode` (from fuzz/). Crashes go to fuzz/artifacts/; copy
//! them into crates/photo/tests/bad/ as regression inputs.
#![no_main]

use libfuzzer_sys::fuzz_target;
use relight_photo::{decode, encode_to_vec, Limits, SaveOptions, Transfer};

fuzz_target!(|data: &[u8]| {
    // Small limits: the fuzzer should find parser bugs, not spend its time allocating.
    let limits = Limits {
        max_width: 2048,
        max_height: 2048,
        max_pixels: 1 << 20,
        max_alloc_bytes: 64 << 20,
    };
    if let Ok(photo) = decode(data, &limits) {
        let t = Transfer::default_for(&photo);
        let linear = photo.to_linear(t);
        let out = photo.image_from_linear(&linear, t).expect("same size");
        let _ = photo.to_rgb8();
        let _ = encode_to_vec(&out, photo.format, &SaveOptions::like(&photo));
    }
});
