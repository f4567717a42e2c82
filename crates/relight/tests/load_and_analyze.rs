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
