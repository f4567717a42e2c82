//! The bound on implausible brightening (`relight_ratio::bound_ratio`) through the library's
//! pipeline, on the transfer that showed the problem: ../shared/data/faces/biden.jpg relit with
//! the light of kodim04.png (eq. 13), whose map is brighter than his where the face mesh's
//! normals over the eyelids point away from his light. Without the bound those pixels came out
//! several times brighter than any of his skin under the new light (a green glow); with it no
//! relit skin pixel exceeds max(I, ρ_max E′(n)).
//!
//! Needs the reference data (../shared or $RELIGHT_SHARED): skipped without it, an error under
//! RELIGHT_REQUIRE_SHARED.

use relight::{
    relight_faces, target, AnalyzeOptions, BackMode, LoadedPhoto, Region, RelightJob,
    RelightOptions, Relighter, RepairMode,
};

/// A portrait of the reference data; `None` (skipped) without it.
fn photo(name: &str) -> Option<LoadedPhoto> {
    let p = relight_testdata::face_photo(name)?;
    Some(LoadedPhoto::load(&p, None).expect("load"))
}

#[test]
fn transfer_never_brightens_a_pixel_past_the_brightest_plausible_skin() {
    let (Some(a), Some(b)) = (photo("biden.jpg"), photo("kodim04.png")) else {
        return;
    };
    let r = Relighter::new();
    let opts = AnalyzeOptions {
        back: BackMode::None, // `relight transfer`'s default
        ..AnalyzeOptions::default()
    };
    let fa = r.analyze(&a, &opts).expect("biden").remove(0);
    let fb = r.analyze(&b, &opts).expect("kodim04").remove(0);
    let new = target::transferred(&fa, &fb.estimate.sh, target::Keep::default());
    let jobs = [RelightJob {
        analysis: &fa,
        target: new,
    }];
    let run = |bound: Option<f32>| {
        relight_faces(
            &a,
            &jobs,
            &RelightOptions {
                repair: RepairMode::Off,
                albedo_bound: bound,
                ..RelightOptions::default()
            },
        )
        .expect("relight")
        .image
    };
    let q = relight::MAX_ALBEDO_QUANTILE;
    let (bounded, raw) = (run(Some(q)), run(None));
    let rho = fa
        .max_albedo(&a.linear, relight::RatioOptions::default().guard, q)
        .expect("trusted skin");
    // The maps relit (the whole head's by default; its normals are the ones the bound uses).
    let m = fa.relit_maps();
    let w = m.window;
    let (mut over_raw, mut over_bounded, mut changed) = (0usize, 0usize, 0usize);
    for i in 0..m.normals.len() {
        // The bound applies to skin (teeth and the whites of the eyes keep eq. 13).
        if m.mask[i] <= 0.0 || m.region[i] != Region::Skin as u8 {
            continue;
        }
        let (x, y) = (w.x0 + i as u32 % w.width, w.y0 + i as u32 / w.width);
        let (orig, e2) = (a.linear.get(x, y), new.eval(m.normals[i]));
        let (pb, pr) = (bounded.get(x, y), raw.get(x, y));
        let mut over = (false, false);
        for ch in 0..3 {
            let cap = orig[ch].max(rho * e2[ch].max(0.0));
            over.0 |= pr[ch] > cap * 1.001 + 1e-6;
            over.1 |= pb[ch] > cap * 1.001 + 1e-6;
        }
        over_raw += usize::from(over.0);
        over_bounded += usize::from(over.1);
        changed += usize::from(pb != pr);
    }
    eprintln!(
        "biden ← kodim04: ρ_max {rho:.2}; skin pixels past the bound: {over_raw} unbounded, \
         {over_bounded} bounded; {changed} pixels changed by the bound"
    );
    assert!(
        over_raw > 200,
        "the unbounded transfer should show the glow ({over_raw})"
    );
    assert_eq!(over_bounded, 0, "bounded pixels past max(I, ρ_max E′)");
    assert!(
        changed >= over_raw,
        "{changed} changed, {over_raw} were over"
    );
}
