//! Turning an error into one line on stderr and an exit code.

use std::fmt;

/// Exit code when no face was found in a photo.
pub const NO_FACE: i32 = 3;

/// Marker error: no face was found (exit code 3). Wrap with `anyhow` context as usual.
#[derive(Debug)]
pub struct NoFace(pub String);

impl fmt::Display for NoFace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "no face found in {}", self.0)
    }
}

impl std::error::Error for NoFace {}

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
            let line: Vec<String> = e.chain().map(|c| c.to_string()).collect();
            eprintln!("relight: {}", line.join(": "));
            if e.chain().any(|c| c.downcast_ref::<NoFace>().is_some()) {
                NO_FACE
            } else {
                1
            }
        }
    }
}
