//! Draws the lit sphere (Fig. 5 insets, eq. 16) of HDR maps given on the command line into a
//! folder: `cargo run -p relight-sh --example spheres -- OUT_DIR MAP...`. The same library calls as
//! `relight sphere` (projection, auto-exposed sphere), without the CLI's heavy dependencies.

use relight_sh::project::latlong_to_radiance;
use relight_sh::sphere::{sphere_picture, Exposure};
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((out, maps)) = args.split_first() else {
        eprintln!("usage: spheres OUT_DIR MAP...");
        std::process::exit(2);
    };
    for m in maps {
        let map = match relight_photo::hdr::read_hdr(Path::new(m)) {
            Ok(map) => map,
            Err(e) => {
                eprintln!("{e}");
                continue;
            }
        };
        let sh =
            latlong_to_radiance(map.width, map.height, &map.pixels, 0.0, 1.0).expect("finite map");
        let pic = sphere_picture(&sh, 64, Exposure::default(), relight_photo::srgb_encode)
            .expect("valid size");
        let raw: Vec<u8> = pic.pixels.iter().flatten().copied().collect();
        let img = image::RgbImage::from_raw(pic.width, pic.height, raw).expect("buffer size");
        let stem = Path::new(m)
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .to_string();
        let dir = Path::new(m)
            .parent()
            .and_then(|p| p.file_name())
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        img.save(Path::new(out).join(format!("{dir}-{stem}.png")))
            .expect("write png");
    }
}
