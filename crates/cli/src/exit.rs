//! Turning an error into one line on stderr and an exit code.

/// Exit code when no face was found in a photo (`relight::Error::NoFace` anywhere in the chain).
pub const NO_FACE: i32 = 3;

/// Prints `relight: <error>: <cause>: ...` on one line and returns the process exit code.
pub fn report(result: anyhow::Result<()>) -> i32 {
    match result {
        Ok(()) => 0,
        Err(e) => {
            // A closed stdout (`relight ... | head`) is a normal end, not an error.
            if let Some(io) = e.downcast_ref::<std::io::Error>() {
                if io.kind() == std::io::ErrorKind::BrokenPipe {
                    return 0;
                }
            }
            let causes: Vec<String> = e.chain().map(|c| c.to_string()).collect();
            eprintln!("relight: {}", relight::one_line(&causes));
            let no_face = |c: &(dyn std::error::Error + 'static)| {
                matches!(
                    c.downcast_ref::<relight::Error>(),
                    Some(relight::Error::NoFace(_))
                )
            };
            if e.chain().any(no_face) {
                NO_FACE
            } else {
                1
            }
        }
    }
}
