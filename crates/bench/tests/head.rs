//! `relight bench head` (issue 13, item 6) as a test: the head scan rendered under five
//! directional lights with ambient, relit by transfer (eq. 13) and rotation (eq. 8) with the
//! face's region and the whole head's, scored against the renders under the target lights. The
//! table is printed; the floors sit just under what was measured (docs/notes/head.md), so that a
//! regression of the head's matte, geometry or blending fails.
//!
//! Needs the reference data's head scan (skipped without it, an error under
//! RELIGHT_REQUIRE_SHARED).

use relight::Relighter;
use relight_bench::head::{run, HeadOptions, Summary};
use relight_testdata::headscan::SCAN;

#[test]
fn the_whole_head_takes_the_transferred_light() {
    let Some(scan) = relight_testdata::shared(SCAN) else {
        return;
    };
    let r = run(&Relighter::new(), &scan, &HeadOptions::default()).expect("bench head");
    let get = |task: &str, region: &str| -> &Summary {
        r.summaries
            .iter()
            .find(|s| s.task == task && s.region == region)
            .expect("summary")
    };
    eprintln!("{}", Summary::HEADER);
    for s in &r.summaries {
        eprintln!("{s}");
    }
    let (tf, th) = (get("transfer", "face"), get("transfer", "head"));
    // Measured (640², session 9): face region 19.98 whole / 26.94 face / 17.85 rest; head
    // region 26.35 / 27.27 / 25.75; identity 17.71 / 17.66 / 17.76. The issue's goals: whole
    // head ≥ 26, rest ≥ 24.
    assert!(
        th.relit.rest >= 24.0 && th.relit.whole >= 26.0,
        "transfer, head region: whole head {:.2} dB, rest of the head {:.2} dB",
        th.relit.whole,
        th.relit.rest
    );
    assert!(
        th.relit.whole > tf.relit.whole + 4.0,
        "transfer: the head region's whole head {:.2} dB vs the face region's {:.2}",
        th.relit.whole,
        tf.relit.whole
    );
    assert!(
        th.relit.face > tf.relit.face - 0.3,
        "transfer: the face with the head region {:.2} dB vs {:.2}",
        th.relit.face,
        tf.relit.face
    );
    let (rf, rh) = (get("rotation", "face"), get("rotation", "head"));
    // Rotation (docs/notes/head.md), measured session 9: face region 23.42 / 25.57 / 22.94,
    // head region 24.18 / 25.45 / 23.25, identity 21.10 / 20.98 / 22.78 (the goals of
    // 26 / 24 are met with back light only: the next test). Both beat the identity over the whole head and on the
    // face; the head region beats the face region over the whole head and leaves the rest of the
    // head better than the input (before the normals were limited to the fitted cone it was
    // 1.1 dB worse).
    for s in [rf, rh] {
        assert!(
            s.relit.whole > s.identity.whole + 1.0 && s.relit.face > s.identity.face + 3.5,
            "rotation, {} region: {:.2} / {:.2} dB vs identity {:.2} / {:.2}",
            s.region,
            s.relit.whole,
            s.relit.face,
            s.identity.whole,
            s.identity.face
        );
    }
    assert!(
        rh.relit.whole > rf.relit.whole + 0.5 && rh.relit.rest > rh.identity.rest,
        "rotation: the head region's whole head {:.2} dB vs the face region's {:.2}, rest {:.2} \
         vs identity {:.2}",
        rh.relit.whole,
        rf.relit.whole,
        rh.relit.rest,
        rh.identity.rest
    );
    assert!(
        rh.relit.face > rf.relit.face - 0.5,
        "rotation: the face with the head region {:.2} dB vs {:.2}",
        rh.relit.face,
        rf.relit.face
    );
}

/// Rotation with the light's own back (`--back light`, docs/notes/estimation.md): behind the face
/// the map follows the photo's dominant light and ambient, as the renders' light does. Measured
/// (release, session 15): head region 26.53 whole / 27.40 face / 25.84 rest against back dark's
/// 24.18 / 25.45 / 23.25. The goals (whole head ≥ 26, rest ≥ 24), with the face no worse
/// than with dark.
#[test]
fn rotation_with_the_light_s_own_back_meets_the_whole_head_goals() {
    let Some(scan) = relight_testdata::shared(SCAN) else {
        return;
    };
    let relighter = Relighter::new();
    let rotation_head = |back| {
        let opts = HeadOptions {
            rotation_back: back,
            ..HeadOptions::default()
        };
        let r = run(&relighter, &scan, &opts).expect("bench head");
        r.summaries
            .into_iter()
            .find(|s| s.task == "rotation" && s.region == "head")
            .expect("summary")
    };
    let (light, dark) = (
        rotation_head(relight::BackMode::Light),
        rotation_head(relight::BackMode::Dark),
    );
    eprintln!("{}\n{light}\n{dark}", Summary::HEADER);
    assert!(
        light.relit.whole >= 26.0 && light.relit.rest >= 24.0,
        "rotation, back light: whole head {:.2} dB, rest of the head {:.2} dB",
        light.relit.whole,
        light.relit.rest
    );
    assert!(
        light.relit.face >= dark.relit.face,
        "rotation: the face {:.2} dB with back light against {:.2} with dark",
        light.relit.face,
        dark.relit.face
    );
}
