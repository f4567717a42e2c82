//! `Relighter::load_and_analyze` (faces found while the photo is converted to linear light) is
//! `LoadedPhoto::from_photo` + `Relighter::analyze`: the same linear pixels, faces, maps and
//! estimates (eq. 16), on the committed astronaut.png, with the face region and the whole head.

use relight::{AnalyzeOptions, LoadedPhoto, RelightRegion, Relighter};

#[test]
fn finding_faces_while_converting_gives_the_same_analysis() {
    let path = relight_testdata::repo("data/astronaut.png");
    let r = Relighter::new();
    for region in [RelightRegion::Face, RelightRegion::Head] {
        let opts = AnalyzeOptions {
            region,
            ..AnalyzeOptions::default()
        };
        let photo = relight::load(&path, &relight::Limits::default()).expect("load");
        let (joined, faces) = r
            .load_and_analyze(photo.clone(), None, &opts)
            .expect("load_and_analyze");
        let one = LoadedPhoto::from_photo(photo, None);
        let apart = r.analyze(&one, &opts).expect("analyze");
        assert_eq!(joined.transfer, one.transfer);
        assert!(
            joined.linear.data == one.linear.data,
            "linear pixels differ"
        );
        assert_eq!(faces.len(), apart.len());
        assert!(!faces.is_empty(), "astronaut.png has a face");
        for (a, b) in faces.iter().zip(&apart) {
            assert_eq!(a.face.bbox, b.face.bbox);
            assert_eq!(a.estimate.sh, b.estimate.sh);
            let (ma, mb) = (a.relit_maps(), b.relit_maps());
            assert_eq!(ma.window, mb.window);
            assert!(
                ma.normals == mb.normals
                    && ma.mask == mb.mask
                    && ma.region == mb.region
                    && ma.depth == mb.depth,
                "{region:?}: maps differ"
            );
            assert_eq!(a.region_maps.is_some(), region == RelightRegion::Head);
        }
    }
}

/// `Relighter::first_look` (the photo converted to linear light over the faces' windows only)
/// finds the same faces with the same maps and estimates as `load_and_analyze`, with the
/// mesh's normals and the refined ones; its partial photo has the whole conversion's pixels
/// inside the windows, converts any span to the same values, and converts whole to the same
/// photo. On astronaut.png and, where ../shared is, biden.jpg (a JPEG) and 32bit.png (two
/// faces).
#[test]
fn a_first_look_is_the_same_analysis_from_the_faces_windows() {
    let mut paths = vec![relight_testdata::repo("data/astronaut.png")];
    for name in ["data/faces/biden.jpg", "data/faces/32bit.png"] {
        paths.extend(relight_testdata::shared(name));
    }
    let r = Relighter::new();
    for path in &paths {
        for normals in [relight::NormalsMode::Mesh, relight::NormalsMode::Refined] {
            let opts = AnalyzeOptions {
                region: RelightRegion::Face,
                normals,
                ..AnalyzeOptions::default()
            };
            let photo = relight::load(path, &relight::Limits::default()).expect("load");
            let (whole, faces) = r
                .load_and_analyze(photo.clone(), None, &opts)
                .expect("load_and_analyze");
            let (first, quick) = r.first_look(photo, None, &opts).expect("first_look");
            let name = path.display();
            assert_eq!(quick.len(), faces.len(), "{name}");
            for (a, b) in quick.iter().zip(&faces) {
                assert_eq!(a.face.bbox, b.face.bbox, "{name}");
                assert!(
                    a.estimate == b.estimate,
                    "{name} {normals:?}: estimates differ"
                );
                assert!(
                    a.maps.window == b.maps.window
                        && a.maps.normals == b.maps.normals
                        && a.maps.mask == b.maps.mask
                        && a.maps.region == b.maps.region,
                    "{name} {normals:?}: maps differ"
                );
                assert!(a.region_maps.is_none());
                let guard = relight::RatioOptions::default().guard;
                assert_eq!(
                    a.max_albedo(first.linear_within(), guard, 0.99),
                    b.max_albedo(&whole.linear, guard, 0.99)
                );
            }
            let (lin, full) = (first.linear_within(), &whole.linear);
            let w = full.width as usize;
            let inside = |x: usize, y: usize| {
                faces.iter().any(|f| {
                    let v = f.maps.window;
                    (v.x0 as usize..(v.x0 + v.width) as usize).contains(&x)
                        && (v.y0 as usize..(v.y0 + v.height) as usize).contains(&y)
                })
            };
            let mut outside_nonzero = 0;
            for (i, (p, q)) in lin.data.iter().zip(&full.data).enumerate() {
                if inside(i % w, i / w) {
                    assert_eq!(p, q, "{name}: pixel {i}");
                } else {
                    assert_eq!(*p, [0.0; 3], "{name}: pixel {i} outside the windows");
                    outside_nonzero += usize::from(*q != [0.0; 3]);
                }
            }
            assert!(
                outside_nonzero > 1000,
                "{name}: the windows are not the whole photo"
            );
            let mut span = vec![[0.0; 3]; 3 * w + 17];
            first.linear_span(5 * w + 3, &mut span);
            assert!(span[..] == full.data[5 * w + 3..8 * w + 20]);
            let loaded = first.to_loaded();
            assert_eq!(loaded.transfer, whole.transfer);
            assert!(
                loaded.linear == whole.linear,
                "{name}: whole conversions differ"
            );
        }
    }
}
