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
            eprintln!("relight: {}", one_line(&causes));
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

/// Joins an error and its causes with ": ", leaving out what is already said: many library
/// errors print their source in their own message (`{path}: {source}`) and also return it as
/// their `source()`, and a context often names the same path as the error it wraps. A cause
/// already contained in the line is dropped, and a cause that starts with the words the line
/// ends with (`… /a.json` + `/a.json: bad`) keeps only its new part.
fn one_line(causes: &[String]) -> String {
    let mut line = String::new();
    for cause in causes {
        let mut c = cause.as_str();
        if line.is_empty() {
            line.push_str(c);
            continue;
        }
        if let Some(i) = c.find(": ") {
            if line.ends_with(&c[..i]) {
                c = &c[i + 2..];
            }
        }
        if c.is_empty() || line.contains(c) {
            continue;
        }
        line.push_str(": ");
        line.push_str(c);
    }
    line
}

#[cfg(test)]
mod tests {
    use super::one_line;

    fn join(parts: &[&str]) -> String {
        one_line(&parts.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    #[test]
    fn a_plain_chain_is_joined() {
        assert_eq!(
            join(&["writing out.png", "permission denied"]),
            "writing out.png: permission denied"
        );
    }

    #[test]
    fn a_source_repeated_in_its_parent_is_said_once() {
        assert_eq!(
            join(&[
                "reading lighting /t/l.json",
                "/t/l.json: sh[0]: invalid length 2",
                "sh[0]: invalid length 2",
            ]),
            "reading lighting /t/l.json: sh[0]: invalid length 2"
        );
    }

    #[test]
    fn different_causes_that_share_words_are_kept() {
        assert_eq!(
            join(&["decoding a.jpg", "a.jpg is truncated", "unexpected end"]),
            "decoding a.jpg: a.jpg is truncated: unexpected end"
        );
    }
}
