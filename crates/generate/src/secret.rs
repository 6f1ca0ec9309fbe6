//! Credentials that never reach a log, an error, a job file or an output.

use std::fmt;

/// An API key or access token. `Debug` and `Display` print `<redacted>`; the value is read only
/// where a request header is built ([`Secret::expose`]).
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(String);

impl Secret {
    pub fn new(value: impl Into<String>) -> Self {
        Self(value.into().trim().to_string())
    }

    pub fn expose(&self) -> &str {
        &self.0
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl fmt::Debug for Secret {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("<redacted>")
    }
}

impl fmt::Display for Secret {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("<redacted>")
    }
}

/// `text` with every occurrence of a secret replaced by `<redacted>`: servers echo request headers
/// in their error bodies, and those bodies end up in job files.
pub fn redact(text: &str, secrets: &[Secret]) -> String {
    let mut out = text.to_string();
    for secret in secrets.iter().filter(|s| s.0.len() >= MIN_REDACTED_LEN) {
        out = out.replace(&secret.0, "<redacted>");
    }
    out
}

/// Shorter values are not secrets worth the name, and replacing them would mangle ordinary text.
const MIN_REDACTED_LEN: usize = 4;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_secret_prints_as_redacted_and_is_removed_from_text() {
        let key = Secret::new("AIzaSyExample123");
        assert_eq!(format!("{key} {key:?}"), "<redacted> <redacted>");
        let echoed = "invalid key AIzaSyExample123 (header x-goog-api-key: AIzaSyExample123)";
        assert_eq!(
            redact(echoed, std::slice::from_ref(&key)),
            "invalid key <redacted> (header x-goog-api-key: <redacted>)"
        );
    }
}
