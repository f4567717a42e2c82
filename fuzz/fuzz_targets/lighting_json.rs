//! Fuzzes the lighting-file parser (`relight_sh::json::parse`): any bytes must give a lighting or
//! a one-line error naming a field, never a panic, a hang or non-finite coefficients.
//! Run: `cargo +nightly fuzz run lighting_json` from the repository root.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match relight_sh::json::parse(text) {
        Ok(file) => {
            let sh = file
                .resolve(|_env| Ok::<_, ()>(relight_sh::ShRgb::ZERO))
                .expect("resolving without environments cannot fail");
            assert!(
                sh.is_finite(),
                "parsed lighting has non-finite coefficients"
            );
            // What parses must survive a round trip through the canonical form.
            let again = relight_sh::json::parse(&relight_sh::json::to_json(&sh, None))
                .expect("canonical JSON must parse");
            assert!(matches!(
                again,
                relight_sh::json::LightingFile::Coefficients(_)
            ));
        }
        Err(e) => assert!(!e.to_string().contains('\n'), "multi-line error: {e}"),
    }
});
