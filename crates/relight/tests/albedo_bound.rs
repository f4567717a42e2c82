//! The bound on implausible brightening (`relight_ratio::bound_ratio`) through the library's
//! pipeline, on the transfer that showed the problem: ../shared/data/faces/biden.jpg relit with
//! the light of kodim04.png (eq. 13), whose map is brighter than his where the face mesh's
//! normals over the eyelids point away from his light. Without the bound those pixels came out
//! several times brighter than any of his skin under the new light (a green glow); with it no
//! relit skin pixel exceeds max(I, ρ_max E′(n) · I / Ī) (`Ī` the local mean the bound judges a
//! pixel by, so that a bounded pixel keeps its texture), and the skin's local brightness (the same
//! local mean of the relit photo) hardly anywhere exceeds the local mean of max(I, ρ_max E′(n)).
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

/// The mean of `v` over the `sel` pixels in the square of `r` around each pixel (`v` itself
/// where there is none), by summed-area tables.
fn box_mean(v: &[[f32; 3]], sel: &[bool], w: usize, h: usize, r: usize) -> Vec<[f32; 3]> {
    let iw = w + 1;
    let mut sum = vec![[0.0f64; 4]; iw * (h + 1)];
    for y in 0..h {
        let mut row = [0.0f64; 4];
        for x in 0..w {
            if sel[y * w + x] {
                for c in 0..3 {
                    row[c] += f64::from(v[y * w + x][c]);
                }
                row[3] += 1.0;
            }
            let above = sum[y * iw + x + 1];
            sum[(y + 1) * iw + x + 1] = std::array::from_fn(|c| above[c] + row[c]);
        }
    }
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
            let s: [f64; 4] = std::array::from_fn(|c| {
                sum[y1 * iw + x1][c] + sum[y0 * iw + x0][c]
                    - sum[y0 * iw + x1][c]
                    - sum[y1 * iw + x0][c]
            });
            if s[3] > 0.0 {
                std::array::from_fn(|c| (s[c] / s[3]) as f32)
            } else {
                v[i]
            }
        })
        .collect()
}

/// How far past the local mean of max(I, ρ_max E′) the relit skin's local mean is counted.
const GLOW: f32 = 1.05;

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
    let local = relight::albedo_reference(&a.linear, &fa).expect("local mean");
    // Local means over the skin (squares about as wide as the bound's cells) of the relit photos
    // and of the brightest each pixel may be judged by itself, max(I, ρ_max E′).
    let (ww, wh) = (w.width as usize, w.height as usize);
    let skin: Vec<bool> = (0..ww * wh)
        .map(|i| m.mask[i] > 0.0 && m.region[i] == Region::Skin as u8)
        .collect();
    let at = |i: usize| (w.x0 + (i % ww) as u32, w.y0 + (i / ww) as u32);
    let cut = |img: &relight::LinearImage| -> Vec<[f32; 3]> {
        (0..ww * wh)
            .map(|i| {
                let (x, y) = at(i);
                img.get(x, y)
            })
            .collect()
    };
    let caps: Vec<[f32; 3]> = (0..ww * wh)
        .map(|i| {
            let (x, y) = at(i);
            let (orig, e2) = (a.linear.get(x, y), new.eval(m.normals[i]));
            std::array::from_fn(|ch| orig[ch].max(rho * e2[ch].max(0.0)))
        })
        .collect();
    let cell = (fa.maps.window.width.max(fa.maps.window.height) as usize / 50).max(2);
    let mean = |v: &[[f32; 3]]| box_mean(v, &skin, ww, wh, cell);
    let (lit_b, lit_r, cap_mean) = (mean(&cut(&bounded)), mean(&cut(&raw)), mean(&caps));
    let (mut over_raw, mut over_bounded, mut changed) = (0usize, 0usize, 0usize);
    let (mut glow_raw, mut glow_bounded) = (0usize, 0usize);
    let mut worst = (0.0f32, 0.0f32);
    for i in 0..m.normals.len() {
        // The bound applies to skin (teeth and the whites of the eyes keep eq. 13).
        if !skin[i] {
            continue;
        }
        let (x, y) = (w.x0 + i as u32 % w.width, w.y0 + i as u32 / w.width);
        let (orig, e2) = (a.linear.get(x, y), new.eval(m.normals[i]));
        let (pb, pr) = (bounded.get(x, y), raw.get(x, y));
        let (mut over, mut glow) = ((false, false), (false, false));
        for ch in 0..3 {
            let plausible = rho * e2[ch].max(0.0);
            let cap = orig[ch].max(plausible * orig[ch] / local[i][ch].max(f32::MIN_POSITIVE));
            over.0 |= pr[ch] > cap * 1.001 + 1e-6;
            over.1 |= pb[ch] > cap * 1.001 + 1e-6;
            let glowing = cap_mean[i][ch] * GLOW + 1e-4;
            glow.0 |= lit_r[i][ch] > glowing;
            glow.1 |= lit_b[i][ch] > glowing;
            worst.0 = worst.0.max(lit_r[i][ch] / (cap_mean[i][ch] + 1e-4));
            worst.1 = worst.1.max(lit_b[i][ch] / (cap_mean[i][ch] + 1e-4));
        }
        over_raw += usize::from(over.0);
        over_bounded += usize::from(over.1);
        glow_raw += usize::from(glow.0);
        glow_bounded += usize::from(glow.1);
        changed += usize::from(pb != pr);
    }
    eprintln!(
        "biden ← kodim04: ρ_max {rho:.2}; skin pixels past the bound: {over_raw} unbounded, \
         {over_bounded} bounded; whose local mean is {GLOW} × that of max(I, ρ_max E′): \
         {glow_raw} unbounded, {glow_bounded} bounded (the most, × {:.4} and × {:.4}); {changed} pixels \
         changed by the bound",
        worst.0,
        worst.1
    );
    assert!(
        over_raw > 200 && glow_raw > 200,
        "the unbounded transfer should show the glow ({over_raw}, {glow_raw})"
    );
    assert_eq!(
        over_bounded, 0,
        "bounded pixels past max(I, ρ_max E′ I / Ī)"
    );
    // Measured: the unbounded transfer's local brightness reached 2.47× the plausible, the
    // bounded 1.00× while every pixel brighter than its kind's local mean was capped at ρ_max E′,
    // 1.195× since such a pixel keeps half its texture's contrast (√(I / Ī), bound.rs): a
    // region brighter than the skin around it (an eyelid under kodim04's light) stays a little
    // brighter, textured, instead of a flat plateau.
    assert!(
        worst.0 > 1.5 && worst.1 < 1.2,
        "the most past the plausible: {:.2} unbounded, {:.2} bounded",
        worst.0,
        worst.1
    );
    // Texture: where the bound acts most, the relit-to-photo ratio between neighbours (horizontal)
    // should vary little, as eq. 13's does (a smooth map over smooth normals); judged by each
    // pixel itself, the bound lifted every pixel to ρ_max E′, the ratio then ∝ 1 / I, the
    // texture gone. That version is computed here from the unbounded result, per channel
    // min(I r, max(I, ρ_max E′)).
    let lum = |p: [f32; 3]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
    let (mut d_bounded, mut d_self) = (Vec::new(), Vec::new());
    for i in 0..m.normals.len() {
        let x = i % ww;
        if x + 1 >= ww || !skin[i] || !skin[i + 1] {
            continue;
        }
        let px = |j: usize| at(j);
        let (a0, a1) = (px(i), px(i + 1));
        let (o0, o1) = (a.linear.get(a0.0, a0.1), a.linear.get(a1.0, a1.1));
        let (b0, b1) = (bounded.get(a0.0, a0.1), bounded.get(a1.0, a1.1));
        // Where the unbounded transfer glows: at least 1.5× past the plausible at both.
        let glows = |o: [f32; 3], r: [f32; 3], n: [f32; 3]| {
            let e2 = new.eval(n);
            (0..3).any(|ch| r[ch] > 1.5 * o[ch].max(rho * e2[ch].max(0.0)))
        };
        if !(glows(o0, raw.get(a0.0, a0.1), m.normals[i])
            && glows(o1, raw.get(a1.0, a1.1), m.normals[i + 1]))
        {
            continue;
        }
        let by_self = |o: [f32; 3], r: [f32; 3], n: [f32; 3]| -> [f32; 3] {
            let e2 = new.eval(n);
            std::array::from_fn(|ch| r[ch].min(o[ch].max(rho * e2[ch].max(0.0))))
        };
        let (s0, s1) = (
            by_self(o0, raw.get(a0.0, a0.1), m.normals[i]),
            by_self(o1, raw.get(a1.0, a1.1), m.normals[i + 1]),
        );
        let dl = |p0: [f32; 3], p1: [f32; 3]| -> Option<f32> {
            let (l0, l1, q0, q1) = (lum(p0), lum(p1), lum(o0), lum(o1));
            (l0 > 1e-4 && l1 > 1e-4 && q0 > 1e-3 && q1 > 1e-3)
                .then(|| ((l1 / q1) / (l0 / q0)).ln().abs())
        };
        if let (Some(b), Some(s)) = (dl(b0, b1), dl(s0, s1)) {
            d_bounded.push(b);
            d_self.push(s);
        }
    }
    let median = |v: &mut Vec<f32>| {
        v.sort_by(f32::total_cmp);
        v[v.len() / 2]
    };
    let (tb, ts) = (median(&mut d_bounded), median(&mut d_self));
    eprintln!(
        "where the unbounded glows ({} pairs): median |Δ log(relit / photo)| between neighbours {tb:.4}, \
         judged by each pixel itself {ts:.4}",
        d_bounded.len()
    );
    assert!(d_bounded.len() > 200 && tb < 0.75 * ts, "{tb} against {ts}");
    assert!(
        changed >= over_raw,
        "{changed} changed, {over_raw} were over"
    );
}
