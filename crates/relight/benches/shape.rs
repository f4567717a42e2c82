//! The face's own geometry (issue 15) against the mesh-only route, on a 1-megapixel photo's
//! face: the estimate of eq. 16 on the mesh's normals (the mesh route), the same with the normals
//! refined from the photo's shading first and the light estimated again
//! (`relight_shape::refine_normals`), and the face's occlusion transfer for its shadows
//! (`relight_shape::occlusion`), alone and with the two estimates more it costs
//! (`ShadowsMode::Soft`, `ShadowsMode::Hard`). The photo is `../shared/data/faces/obama.jpg` (910×1137) where
//! the reference data is there, else the committed astronaut.png (512²).
//!
//!     cargo bench -p relight --bench shape

use criterion::{criterion_group, criterion_main, Criterion};
use relight::{
    estimate_face_with, AnalyzeOptions, EstimateOptions, FaceSelect, FaceShape, Geometry,
    NormalsMode, RelightRegion, Relighter, ShadowsMode,
};

fn bench(c: &mut Criterion) {
    let path = relight_testdata::shared("data/faces/obama.jpg")
        .unwrap_or_else(|| relight_testdata::repo("data/astronaut.png"));
    let photo = relight::LoadedPhoto::load(&path, None).expect("the photo loads");
    let relighter = Relighter::with_models().expect("the models load");
    let a = relighter
        .analyze(
            &photo,
            &AnalyzeOptions {
                face: FaceSelect::Index(0),
                region: RelightRegion::Face,
                ..AnalyzeOptions::default()
            },
        )
        .expect("a face")
        .remove(0);
    let g = Geometry {
        face: a.face.clone(),
        maps: a.maps.clone(),
    };
    let win = a.maps.window;
    eprintln!(
        "{}: {}×{}, the face's window {}×{}",
        path.display(),
        photo.photo.width(),
        photo.photo.height(),
        win.width,
        win.height
    );
    let opts = EstimateOptions::default();
    let mut group = c.benchmark_group("shape");
    let shape = |normals, shadows| FaceShape { normals, shadows };
    let run = |s: FaceShape| estimate_face_with(&photo, &g, &opts, s).unwrap();
    group.bench_function("estimate, mesh normals (the mesh route)", |b| {
        b.iter(|| run(shape(NormalsMode::Mesh, ShadowsMode::Off)))
    });
    group.bench_function("estimate, refined normals (refine + estimate again)", |b| {
        b.iter(|| run(shape(NormalsMode::Refined, ShadowsMode::Off)))
    });
    group.bench_function(
        "estimate with soft shadows (occlusion + two estimates more)",
        |b| b.iter(|| run(shape(NormalsMode::Mesh, ShadowsMode::Soft))),
    );
    group.bench_function(
        "estimate with hard shadows (occlusion + two estimates more)",
        |b| b.iter(|| run(shape(NormalsMode::Mesh, ShadowsMode::Hard))),
    );
    group.bench_function("estimate, refined normals and hard shadows", |b| {
        b.iter(|| run(shape(NormalsMode::Refined, ShadowsMode::Hard)))
    });
    let size = (win.width as usize, win.height as usize);
    group.bench_function("occlusion transfer (shadows)", |b| {
        b.iter(|| {
            relight_shape::occlusion(
                &a.maps.depth,
                &a.maps.normals,
                size,
                &relight_shape::ShadowOptions::default(),
            )
            .unwrap()
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
