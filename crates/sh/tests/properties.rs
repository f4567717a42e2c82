//! Property tests of the invariants the lighting math must keep: the two evaluators of eq. 16
//! agree, rotation commutes with evaluation (§3.2), light adds linearly, the plausibility repair
//! is feasible and never farther than an obvious feasible point, and the lighting-file parser
//! never panics on random or mutated input.

use proptest::prelude::*;
use relight_sh::eval::{eval_batch, Polynomial};
use relight_sh::lambert::QuadraticForm;
use relight_sh::plausible::{check_nonnegative, nearest_nonnegative};
use relight_sh::rotate::{rotate, Rotation};
use relight_sh::ShRgb;

fn sh_strategy() -> impl Strategy<Value = ShRgb> {
    proptest::array::uniform9(proptest::array::uniform3(-2.0f32..2.0)).prop_map(ShRgb)
}

fn unit_strategy() -> impl Strategy<Value = [f32; 3]> {
    (-1.0f32..1.0, 0.0f32..std::f32::consts::TAU).prop_map(|(z, phi)| {
        let r = (1.0 - z * z).max(0.0).sqrt();
        [r * phi.cos(), r * phi.sin(), z]
    })
}

fn close(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn quadratic_form_equals_basis_evaluator(sh in sh_strategy(), n in unit_strategy()) {
        let a = sh.eval(n);
        let b = QuadraticForm::from_radiance(&sh).eval(n);
        let c = Polynomial::new(&sh).eval(n);
        prop_assert!(close(a, b, 2e-5), "basis {a:?} vs quadratic form {b:?}");
        prop_assert!(close(a, c, 2e-5), "basis {a:?} vs polynomial {c:?}");
    }

    #[test]
    fn rotating_coefficients_equals_evaluating_at_inverse_rotated_normal(
        sh in sh_strategy(),
        n in unit_strategy(),
        yaw in -360.0f64..360.0, pitch in -360.0f64..360.0, roll in -360.0f64..360.0,
        axis in proptest::array::uniform3(-1.0f64..1.0), angle in -720.0f64..720.0,
    ) {
        let rotations = [
            Rotation::from_yaw_pitch_roll(yaw, pitch, roll).unwrap(),
            Rotation::from_axis_angle([axis[0], axis[1], axis[2] + 1e-3], angle).unwrap(),
        ];
        for r in rotations {
            let rotated = rotate(&sh, &r).eval(n);
            let direct = sh.eval(r.inverse().apply(n));
            prop_assert!(close(rotated, direct, 1e-5), "{rotated:?} vs {direct:?}");
            // From the matrix, too (the third way to specify a rotation).
            let m = Rotation::from_matrix(r.matrix()).unwrap();
            prop_assert!(close(rotate(&sh, &m).eval(n), direct, 1e-5));
        }
    }

    #[test]
    fn rotation_then_inverse_is_identity(sh in sh_strategy(), yaw in -180.0f64..180.0, pitch in -90.0f64..90.0) {
        let r = Rotation::from_yaw_pitch_roll(yaw, pitch, 0.0).unwrap();
        let back = rotate(&rotate(&sh, &r), &r.inverse());
        for (a, b) in sh.0.iter().zip(back.0.iter()) {
            prop_assert!(close(*a, *b, 1e-5));
        }
    }

    #[test]
    fn evaluation_is_linear_in_the_lighting(a in sh_strategy(), b in sh_strategy(), k in -3.0f32..3.0, n in unit_strategy()) {
        let lhs = a.add(&b.scale(k)).eval(n);
        let (ea, eb) = (a.eval(n), b.eval(n));
        let rhs = [ea[0] + k * eb[0], ea[1] + k * eb[1], ea[2] + k * eb[2]];
        prop_assert!(close(lhs, rhs, 1e-4));
        let normals = vec![n; 3];
        let mut out = vec![[0.0; 3]; 3];
        eval_batch(&a, &normals, &mut out);
        prop_assert!(close(out[2], ea, 1e-5));
    }

    #[test]
    fn nearest_nonnegative_is_feasible_and_no_farther_than_a_dc_lift(sh in sh_strategy()) {
        let fixed = nearest_nonnegative(&sh);
        let check = check_nonnegative(&fixed);
        prop_assert!(check.is_nonnegative(1e-6), "still negative: {:?}", check.min);
        // Lifting the constant term until the minimum is 0 is one feasible point; the nearest
        // must be at least as close (per channel), up to the final tiny lift.
        let before = check_nonnegative(&sh);
        for ch in 0..3 {
            let lift = (-before.min[ch]).max(0.0) / relight_sh::basis::C00;
            let dist: f32 = (0..9).map(|i| (fixed.0[i][ch] - sh.0[i][ch]).powi(2)).sum::<f32>().sqrt();
            prop_assert!(dist <= lift * 1.001 + 1e-4, "channel {ch}: {dist} > {lift}");
        }
    }

    #[test]
    fn parser_never_panics_on_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = relight_sh::json::parse(&text);
    }

    #[test]
    fn parser_never_panics_on_mutated_documents(
        which in 0usize..3,
        edits in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..4, any::<char>()), 1..8),
    ) {
        let docs = [
            r#"{"version": 1, "sh": [[1,1,1],[0,0,0],[0.5,0.5,0.5],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0]]}"#,
            r#"{"version":1,"lights":[{"type":"directional","direction":[0,0,1],"color":[1,0.9,0.8],"intensity":0.8},{"type":"disc","direction":[1,0,0],"radius_deg":20},{"type":"ambient","intensity":0.1},{"type":"environment","path":"a.exr","yaw_deg":30}]}"#,
            r#"{"version":1,"environment":{"path":"x.hdr","yaw_deg":-45,"intensity":0.5}}"#,
        ];
        let mut chars: Vec<char> = docs[which].chars().collect();
        for (at, op, c) in edits {
            if chars.is_empty() { break; }
            let i = at.index(chars.len());
            match op {
                0 => { chars.remove(i); }
                1 => chars.insert(i, c),
                2 => chars[i] = c,
                _ => { let d = chars[i]; chars.insert(i, d); }
            }
        }
        let text: String = chars.into_iter().collect();
        match relight_sh::json::parse(&text) {
            Ok(f) => {
                // Whatever parses must resolve to finite coefficients.
                let sh = f.resolve(|_| Ok::<_, ()>(ShRgb::ZERO)).unwrap();
                prop_assert!(sh.is_finite());
            }
            Err(e) => prop_assert!(!e.to_string().contains('\n'), "multi-line error: {e}"),
        }
    }
}

/// The lighting parser's errors stay one line when a key holds a newline escape (the bug the
/// `landmarks_json` fuzz target found in the landmark parser, checked here for its twin).
#[test]
fn a_newline_in_a_key_gives_a_one_line_error() {
    for text in [
        "{\"version\": 1, \"sh\\n x\": 1}",
        "{\"version\": 1, \"lights\": [{\"dir\\nection\": [0, 0, 1]}]}",
        "{\"version\": 1, \"sh\": \"a\\nb\"}",
    ] {
        let e = relight_sh::json::parse(text).unwrap_err();
        assert!(!e.to_string().contains('\n'), "{text}: {e:?}");
    }
}
