//! Speed of the whole head's normals (`relight_head::geometry`: the matte's inflation on a
//! coarse grid, the mesh's residuals extended harmonically, normals evaluated at every pixel),
//! the normals the ratio image of the paper's eq. 8/13 uses outside the face mesh, on a
//! 1-megapixel photo with one face. Budget (issue 13): about 7 ms of CPU.
//!
//! Baselines in the same run: the face rasterizer (`relight_face::raster::rasterize`) for the
//! same face, and a copy of a normal buffer the size of the head's window. The photo's pixels
//! are given too (`head_geometry_in_photo`, as `relight` calls it), so that the mixed pixels of
//! the matte's edge weigh the person's share of their light. Before criterion
//! runs, a plain timing loop prints the medians and the ratios.
//!
//!     RAYON_NUM_THREADS=1 cargo bench -p relight-head --bench geometry
//!
//! for the CPU time on one core (the per-pixel pass is split over rayon's threads).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use relight_face::manual::Pose;
use relight_face::raster::{rasterize, RasterOptions};
use relight_face::Face;
use relight_head::geometry::{head_geometry, head_geometry_in_photo, Extent, GeometryOptions};
use std::time::Instant;

const W: u32 = 1000;
const H: u32 = 1000;

/// A face about 330 px from forehead to chin, turned a little, a soft matte of a head on
/// shoulders around it, and the photo's linear pixels: a darker person with a fine texture before a
/// brighter background, mixed under the matte's soft edge.
fn case() -> (Face, Vec<f32>, Vec<[f32; 3]>) {
    let landmarks = Pose::from_angles(0.3, -0.1, 0.05, 20.0, [500.0, 430.0]).landmarks();
    let face = Face {
        bbox: [0.0; 4],
        score: 1.0,
        landmarks,
    };
    let t = face.landmarks[10];
    let c = face.landmarks[152];
    let len = ((t[0] - c[0]).powi(2) + (t[1] - c[1]).powi(2)).sqrt();
    let (hx, hy) = ((t[0] + c[0]) / 2.0, (t[1] + c[1]) / 2.0 - 0.2 * len);
    let mut matte = vec![0.0f32; (W * H) as usize];
    for y in 0..H as usize {
        for x in 0..W as usize {
            let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
            let head = ((px - hx) / (0.55 * len)).powi(2) + ((py - hy) / (0.75 * len)).powi(2);
            let neck = (px - hx).abs() < 0.3 * len && py > hy && py < c[1] + 0.6 * len;
            let body = ((px - hx) / (1.4 * len)).powi(2)
                + ((py - (c[1] + 1.3 * len)) / (0.8 * len)).powi(2);
            let d = head.min(body);
            // A soft edge about 40 px wide, and inside it values a little under 1 at about
            // every second pixel, as the person matte's model gives them: on the corpus's
            // photos about half of a head's window is neither 0 nor 1.
            let a = ((1.0 - d.sqrt()) * 0.6 * len / 40.0 + 0.5).clamp(0.0, 1.0);
            let a = if neck { 1.0 } else { a };
            let dip = if (x * 31 + y * 17) % 7 < 3 {
                0.004
            } else {
                0.0
            };
            matte[y * W as usize + x] = if a > 0.0 { a - dip * a } else { 0.0 };
        }
    }
    let linear = matte
        .iter()
        .enumerate()
        .map(|(i, &a)| {
            let texture = 0.05 * (((i * 7919) % 13) as f32 / 13.0);
            let person = [0.25 + texture, 0.18 + texture, 0.15 + texture];
            person.map(|p| a * p + (1.0 - a) * 0.6)
        })
        .collect();
    (face, matte, linear)
}

fn median_ms(mut f: impl FnMut(), n: usize) -> f64 {
    let mut t: Vec<f64> = (0..n)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[n / 2]
}

fn bench(c: &mut Criterion) {
    let (face, matte, linear) = case();
    let ropts = RasterOptions::default();
    let maps = rasterize(&face, W, H, &ropts);
    let opts = GeometryOptions::default();
    let person = GeometryOptions {
        extent: Extent::Person,
        ..opts
    };
    let head = head_geometry(W, H, &matte, &[(&face, &maps)], &opts);
    let win = head[0].window;
    let buf = head[0].normals.clone();
    let mixed = (win.y0..win.y0 + win.height)
        .flat_map(|y| (win.x0..win.x0 + win.width).map(move |x| (y * W + x) as usize))
        .filter(|&i| matte[i] > 0.0 && matte[i] < 1.0)
        .count();
    eprintln!(
        "1-MP photo: face window {}×{}, head window {}×{} ({:.0} % of it mixed), grid {}",
        maps.window.width,
        maps.window.height,
        win.width,
        win.height,
        100.0 * mixed as f64 / (win.width * win.height) as f64,
        opts.grid
    );

    let geo = median_ms(
        || {
            black_box(head_geometry(
                W,
                H,
                black_box(&matte),
                &[(&face, &maps)],
                &opts,
            ));
        },
        41,
    );
    let photo = median_ms(
        || {
            black_box(head_geometry_in_photo(
                W,
                H,
                black_box(&matte),
                black_box(&linear),
                &[(&face, &maps)],
                &opts,
            ));
        },
        41,
    );
    let ras = median_ms(
        || {
            black_box(rasterize(black_box(&face), W, H, &ropts));
        },
        41,
    );
    let cpy = median_ms(
        || {
            black_box(black_box(&buf).clone());
        },
        41,
    );
    eprintln!(
        "medians: head geometry {geo:.2} ms, with the photo's pixels {photo:.2} ms, rasterize \
         {ras:.2} ms ({:.2}×, {:.2}×), copy of the normals {cpy:.3} ms ({:.1}×, {:.1}×); threads {}",
        geo / ras,
        photo / ras,
        geo / cpy,
        photo / cpy,
        rayon::current_num_threads()
    );

    c.bench_function("baseline: copy the head's normal buffer (1 MP)", |b| {
        b.iter(|| black_box(black_box(&buf).clone()))
    });
    c.bench_function("baseline: rasterize the face (1 MP)", |b| {
        b.iter(|| black_box(rasterize(black_box(&face), W, H, &ropts)))
    });
    c.bench_function("head geometry, head (1 MP)", |b| {
        b.iter(|| {
            black_box(head_geometry(
                W,
                H,
                black_box(&matte),
                &[(&face, &maps)],
                &opts,
            ))
        })
    });
    c.bench_function("head geometry with the photo's pixels, head (1 MP)", |b| {
        b.iter(|| {
            black_box(head_geometry_in_photo(
                W,
                H,
                black_box(&matte),
                black_box(&linear),
                &[(&face, &maps)],
                &opts,
            ))
        })
    });
    c.bench_function("head geometry, person (1 MP)", |b| {
        b.iter(|| {
            black_box(head_geometry(
                W,
                H,
                black_box(&matte),
                &[(&face, &maps)],
                &person,
            ))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
