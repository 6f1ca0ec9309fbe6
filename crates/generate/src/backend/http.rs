//! The HTTP plumbing every network backend shares: JSON requests, error classification
//! (429/5xx/timeouts retryable, other 4xx fatal), `Retry-After`, downloads that send credentials
//! only to the origin they belong to, and redaction of secrets from every message.

use std::io::{Read, Write};
use std::time::Duration;

use reqwest::blocking::{Client, RequestBuilder, Response};
use reqwest::header::{HeaderMap, HeaderName, HeaderValue, LOCATION, RETRY_AFTER};
use serde_json::Value;

use super::{BackendError, HttpTimeouts};
use crate::secret::{Secret, redact};

/// Redirect hops a download follows before giving up.
const MAX_REDIRECTS: usize = 8;
/// How much of an error body goes into a message.
const ERROR_BODY_CHARS: usize = 300;

pub(crate) struct Http {
    api: Client,
    download: Client,
    secrets: Vec<Secret>,
    timeouts: HttpTimeouts,
}

impl Http {
    pub(crate) fn new(timeouts: HttpTimeouts, secrets: Vec<Secret>) -> Result<Self, String> {
        let build = |timeout: Duration| {
            Client::builder()
                .timeout(timeout)
                .connect_timeout(timeout.min(Duration::from_secs(30)))
                .redirect(reqwest::redirect::Policy::none())
                .user_agent(concat!("understudy/", env!("CARGO_PKG_VERSION")))
                .build()
                .map_err(|e| format!("cannot make an HTTP client: {e}"))
        };
        Ok(Self { api: build(timeouts.request)?, download: build(timeouts.download)?, secrets, timeouts })
    }

    pub(crate) fn client(&self) -> &Client {
        &self.api
    }

    pub(crate) fn secrets(&self) -> &[Secret] {
        &self.secrets
    }

    /// Sends a request and parses its JSON answer; `what` names the call in messages.
    pub(crate) fn json(&self, request: RequestBuilder, what: &str) -> Result<Value, BackendError> {
        let response = request.send().map_err(|e| self.transport(what, &e, self.timeouts.request))?;
        let response = self.check_status(response, what)?;
        let text = response.text().map_err(|e| self.transport(what, &e, self.timeouts.request))?;
        serde_json::from_str(&text).map_err(|e| {
            BackendError::retryable(self.scrub(&format!("{what}: the answer is not JSON ({e}): {}", excerpt(&text))))
        })
    }

    /// Streams `url` into `out`. `auth` headers go only to `url`'s own origin: a redirect to
    /// another host (signed storage URLs) is followed without them.
    pub(crate) fn download(&self, url: &str, auth: &HeaderMap, out: &mut dyn Write) -> Result<u64, BackendError> {
        let what = "download";
        let mut current = reqwest::Url::parse(url)
            .map_err(|e| BackendError::fatal(self.scrub(&format!("{what}: bad URL {url}: {e}"))))?;
        let origin = current.origin();
        for _ in 0..=MAX_REDIRECTS {
            let mut request = self.download.get(current.clone());
            if current.origin() == origin {
                request = request.headers(auth.clone());
            }
            let response = request.send().map_err(|e| self.transport(what, &e, self.timeouts.download))?;
            if response.status().is_redirection() {
                let location = response.headers().get(LOCATION).and_then(|v| v.to_str().ok()).ok_or_else(|| {
                    BackendError::fatal(format!("{what}: HTTP {} without a Location", response.status().as_u16()))
                })?;
                current = current
                    .join(location)
                    .map_err(|e| BackendError::fatal(self.scrub(&format!("{what}: bad redirect {location}: {e}"))))?;
                continue;
            }
            let mut response = self.check_status(response, what)?;
            let expected = response.content_length();
            let written = copy(&mut response, out)
                .map_err(|e| BackendError::retryable(self.scrub(&format!("{what}: the transfer broke off: {e}"))))?;
            if let Some(expected) = expected.filter(|&n| n != written) {
                return Err(BackendError::retryable(format!("{what}: got {written} of {expected} bytes")));
            }
            return Ok(written);
        }
        Err(BackendError::fatal(format!("{what}: more than {MAX_REDIRECTS} redirects")))
    }

    fn check_status(&self, response: Response, what: &str) -> Result<Response, BackendError> {
        let status = response.status();
        if status.is_success() {
            return Ok(response);
        }
        let retry_after = response
            .headers()
            .get(RETRY_AFTER)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.trim().parse::<f64>().ok())
            .map(Duration::from_secs_f64);
        let body = response.text().unwrap_or_default();
        let message = self.scrub(&format!("{what}: HTTP {}{}", status.as_u16(), describe_error_body(&body)));
        if status.as_u16() == 429 || status.is_server_error() || status.as_u16() == 408 {
            Err(BackendError::Retryable { message, retry_after })
        } else {
            Err(BackendError::Fatal { message })
        }
    }

    fn transport(&self, what: &str, e: &reqwest::Error, timeout: Duration) -> BackendError {
        let message = if e.is_timeout() {
            format!("{what}: no answer within {:.1} s", timeout.as_secs_f64())
        } else if e.is_connect() {
            format!("{what}: cannot connect: {}", root_cause(e))
        } else {
            format!("{what}: {}", root_cause(e))
        };
        // A request that was never built (bad header value) will not get better by retrying.
        if e.is_builder() {
            BackendError::fatal(self.scrub(&message))
        } else {
            BackendError::retryable(self.scrub(&message))
        }
    }

    pub(crate) fn scrub(&self, text: &str) -> String {
        redact(text, &self.secrets)
    }
}

/// A header map with one credential header.
pub(crate) fn auth_header(name: &'static str, value: &str) -> Result<HeaderMap, String> {
    let mut headers = HeaderMap::new();
    let mut value =
        HeaderValue::from_str(value).map_err(|_| format!("the credential for {name} is not a valid header value"))?;
    value.set_sensitive(true);
    headers.insert(HeaderName::from_static(name), value);
    Ok(headers)
}

fn copy(from: &mut Response, to: &mut dyn Write) -> std::io::Result<u64> {
    let mut buffer = vec![0u8; 64 * 1024];
    let mut total = 0u64;
    loop {
        let n = from.read(&mut buffer)?;
        if n == 0 {
            return Ok(total);
        }
        to.write_all(&buffer[..n])?;
        total += n as u64;
    }
}

/// Google's `{"error": {"code", "status", "message"}}`, ComfyUI's `{"error": {"message"}}`, or the
/// start of the body.
fn describe_error_body(body: &str) -> String {
    let Ok(json) = serde_json::from_str::<Value>(body) else {
        return if body.trim().is_empty() { String::new() } else { format!(": {}", excerpt(body)) };
    };
    let error = &json["error"];
    let status = error["status"].as_str().unwrap_or_default();
    let message = error["message"].as_str().or_else(|| error.as_str()).unwrap_or_default();
    match (status.is_empty(), message.is_empty()) {
        (true, true) => format!(": {}", excerpt(body)),
        (true, false) => format!(": {message}"),
        (false, true) => format!(" {status}"),
        (false, false) => format!(" {status}: {message}"),
    }
}

fn excerpt(text: &str) -> String {
    let squashed = text.split_whitespace().collect::<Vec<_>>().join(" ");
    match squashed.char_indices().nth(ERROR_BODY_CHARS) {
        Some((cut, _)) => format!("{}…", &squashed[..cut]),
        None => squashed,
    }
}

fn root_cause(e: &(dyn std::error::Error + 'static)) -> String {
    let mut cause = e;
    let mut text = e.to_string();
    while let Some(next) = cause.source() {
        text = next.to_string();
        cause = next;
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_bodies_read_as_one_line() {
        let google = r#"{"error": {"code": 429, "message": "Quota exceeded", "status": "RESOURCE_EXHAUSTED"}}"#;
        assert_eq!(describe_error_body(google), " RESOURCE_EXHAUSTED: Quota exceeded");
        assert_eq!(describe_error_body(r#"{"error": {"type": "x", "message": "no such node"}}"#), ": no such node");
        assert_eq!(describe_error_body("<html>\n  Bad   gateway</html>"), ": <html> Bad gateway</html>");
        assert_eq!(describe_error_body(""), "");
        assert!(excerpt(&"x".repeat(1000)).ends_with('…'));
    }
}
