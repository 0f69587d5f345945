//! One JSON POST to a model endpoint: under the provider's limit, bounded in time,
//! retried by the retry policy. Shared by the OpenAI-compatible and Anthropic adapters.

use std::sync::Arc;
use std::time::{Duration, SystemTime};

use bytes::Bytes;
use reqwest::header::{CONTENT_TYPE, HeaderMap, HeaderName, HeaderValue, RETRY_AFTER};
use tokio::sync::Semaphore;

use super::LlmError;
use super::retry::{Failure, RetryPolicy, parse_retry_after, parse_retry_after_ms};

/// The planner role of a request travels in this header (never in the prompt), so a
/// server log, a proxy or the scripted server can tell the roles apart.
pub const ROLE_HEADER: &str = "x-dreamscope-role";

/// How much of an error body goes into an error message.
const ERROR_BODY_LIMIT: usize = 2000;

pub(crate) struct JsonPost {
    client: reqwest::Client,
    endpoint: String,
    timeout: Duration,
    limiter: Arc<Semaphore>,
    retry: RetryPolicy,
}

/// What every adapter's constructor needs to know about its endpoint.
pub(crate) struct Endpoint<'a> {
    pub base_url: &'a str,
    /// Appended to the base URL, e.g. `/chat/completions`.
    pub path: &'a str,
    pub model: &'a str,
    pub timeout: Duration,
    pub limiter: &'a Arc<Semaphore>,
    pub retry: RetryPolicy,
}

impl JsonPost {
    /// The poster for a model's endpoint; a model must be named.
    pub(crate) fn for_model(e: Endpoint<'_>) -> Result<JsonPost, LlmError> {
        if e.model.trim().is_empty() {
            return Err(LlmError::Config(format!(
                "no model named for {}; set `model` in the models file",
                e.base_url
            )));
        }
        let endpoint = format!("{}{}", e.base_url.trim_end_matches('/'), e.path);
        JsonPost::new(endpoint, e.timeout, Arc::clone(e.limiter), e.retry)
    }

    pub(crate) fn new(
        endpoint: String,
        timeout: Duration,
        limiter: Arc<Semaphore>,
        retry: RetryPolicy,
    ) -> Result<JsonPost, LlmError> {
        let parsed = url::Url::parse(&endpoint)
            .map_err(|e| LlmError::Config(format!("base_url gives {endpoint:?}: {e}")))?;
        if !matches!(parsed.scheme(), "http" | "https") {
            return Err(LlmError::Config(format!(
                "base_url must start with http:// or https://, not {endpoint:?}"
            )));
        }
        crate::install_crypto_provider();
        let mut builder = reqwest::Client::builder()
            .user_agent(concat!("dreamscope/", env!("CARGO_PKG_VERSION")));
        // A model on this machine (vLLM, Ollama, the scripted server) must never be
        // reached through a proxy from the environment.
        if is_loopback(&parsed) {
            builder = builder.no_proxy();
        }
        let client = builder
            .build()
            .map_err(|e| LlmError::Config(format!("cannot build an HTTP client: {e}")))?;
        Ok(JsonPost {
            client,
            endpoint,
            timeout,
            limiter,
            retry,
        })
    }

    pub(crate) fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// POSTs `body` (JSON) with `headers`. Gives the 2xx answer's body or the last
    /// failure, and the number of HTTP requests sent.
    pub(crate) async fn send(
        &self,
        role: &str,
        headers: &HeaderMap,
        body: Bytes,
    ) -> (Result<Bytes, LlmError>, u32) {
        self.send_mapping(role, headers, body, |e| e).await
    }

    /// [`JsonPost::send`] for a body with images or typed content parts: an
    /// error that says the server cannot read those (a text-only model) is
    /// [`LlmError::VisionRefused`] at once, not retried, since every retry
    /// would be refused the same way.
    pub(crate) async fn send_with_images(
        &self,
        role: &str,
        headers: &HeaderMap,
        body: Bytes,
    ) -> (Result<Bytes, LlmError>, u32) {
        self.send_mapping(role, headers, body, vision_refusal).await
    }

    /// Sends with retries; each attempt's error passes `on_error` first, so
    /// what it turns into a final error is not retried.
    async fn send_mapping(
        &self,
        role: &str,
        headers: &HeaderMap,
        body: Bytes,
        on_error: fn(Failure) -> Failure,
    ) -> (Result<Bytes, LlmError>, u32) {
        self.retry
            .run(fastrand::f64, || {
                let body = body.clone();
                async move { self.attempt(role, headers, body).await.map_err(on_error) }
            })
            .await
    }

    async fn attempt(
        &self,
        role: &str,
        headers: &HeaderMap,
        body: Bytes,
    ) -> Result<Bytes, Failure> {
        // The permit is held for the HTTP exchange only, not while backing off, so one
        // rate-limited call does not starve the provider's other calls.
        let _permit = self
            .limiter
            .acquire()
            .await
            .map_err(|_| LlmError::Cancelled { role: role.into() })?;
        let exchange = async {
            let response = self
                .client
                .post(&self.endpoint)
                .headers(headers.clone())
                .header(CONTENT_TYPE, "application/json")
                .body(body)
                .send()
                .await?;
            let status = response.status();
            let headers = response.headers().clone();
            let bytes = response.bytes().await?;
            Ok::<_, reqwest::Error>((status, headers, bytes))
        };
        let timeout = || LlmError::Timeout {
            role: role.into(),
            endpoint: self.endpoint.clone(),
            after: self.timeout,
        };
        match tokio::time::timeout(self.timeout, exchange).await {
            Err(_) => Err(timeout().into()),
            Ok(Err(e)) if e.is_timeout() => Err(timeout().into()),
            Ok(Err(e)) => Err(LlmError::Connect {
                role: role.into(),
                endpoint: self.endpoint.clone(),
                reason: error_chain(&e),
            }
            .into()),
            Ok(Ok((status, _, bytes))) if status.is_success() => Ok(bytes),
            Ok(Ok((status, headers, bytes))) => Err(Failure {
                error: LlmError::Status {
                    role: role.into(),
                    endpoint: self.endpoint.clone(),
                    status: status.as_u16(),
                    body: snippet(&bytes),
                },
                retry_after: retry_after(&headers),
            }),
        }
    }
}

/// The statuses a model server answers an image it cannot read with: a bad
/// request or media type, an unprocessable body, or (llama.cpp's text-only
/// chat templates) a template that failed on a list of content parts.
/// Gateway errors, rate limits and the like are about something else.
const REFUSAL_STATUSES: [u16; 4] = [400, 415, 422, 500];

/// Phrases of a refusal to read images or content parts, lower case, with
/// JSON's escaping of quotes removed: llama.cpp's `can only concatenate str
/// (not "list") to str`, Ollama's `does not support images`, and messages
/// that a content must be a string. Bare words like `content` or `list`
/// are not enough: OpenAI's `messages[1].content: string too long` and a
/// proxy page's `<meta content=...>` are other failures.
const REFUSAL_PHRASES: [&str; 7] = [
    "image",
    "vision",
    "multimodal",
    "not \"list\"",
    "must be a string",
    "should be a valid string",
    "content parts",
];

/// A refused request with images (only those are passed here) whose status
/// and error body say the server cannot read them, as
/// [`LlmError::VisionRefused`], which is not retried.
fn vision_refusal(failure: Failure) -> Failure {
    let LlmError::Status {
        role,
        endpoint,
        status,
        body,
    } = failure.error
    else {
        return failure;
    };
    let lower = body.to_ascii_lowercase().replace('\\', "");
    // An HTML page is a proxy's or gateway's, not the model server's answer.
    let html = lower.trim_start().starts_with('<');
    let refuses_parts = REFUSAL_PHRASES.iter().any(|p| lower.contains(p));
    let error = if REFUSAL_STATUSES.contains(&status) && !html && refuses_parts {
        LlmError::VisionRefused {
            role,
            endpoint,
            status,
            body,
        }
    } else {
        LlmError::Status {
            role,
            endpoint,
            status,
            body,
        }
    };
    Failure { error, ..failure }
}

/// Builds a header value, or says which setting holds a character HTTP cannot carry.
pub(crate) fn header_value(what: &str, value: &str) -> Result<HeaderValue, LlmError> {
    HeaderValue::from_str(value).map_err(|_| {
        LlmError::Config(format!(
            "the {what} contains characters an HTTP header cannot carry"
        ))
    })
}

/// Inserts the role header every adapter sends.
pub(crate) fn insert_role(headers: &mut HeaderMap, role: &str) -> Result<(), LlmError> {
    headers.insert(
        HeaderName::from_static(ROLE_HEADER),
        header_value("role name", role)?,
    );
    Ok(())
}

/// A secret header: marked sensitive so HTTP-level debug logs leave it out.
pub(crate) fn secret_value(what: &str, value: &str) -> Result<HeaderValue, LlmError> {
    let mut v = header_value(what, value)?;
    v.set_sensitive(true);
    Ok(v)
}

fn retry_after(headers: &HeaderMap) -> Option<Duration> {
    let text = |name: &str| headers.get(name).and_then(|v| v.to_str().ok());
    text("retry-after-ms")
        .and_then(parse_retry_after_ms)
        .or_else(|| {
            text(RETRY_AFTER.as_str()).and_then(|v| parse_retry_after(v, SystemTime::now()))
        })
}

fn is_loopback(url: &url::Url) -> bool {
    match url.host() {
        Some(url::Host::Domain(d)) => d.eq_ignore_ascii_case("localhost"),
        Some(url::Host::Ipv4(ip)) => ip.is_loopback(),
        Some(url::Host::Ipv6(ip)) => ip.is_loopback(),
        None => false,
    }
}

/// reqwest's own message is only "error sending request"; the cause is further down.
fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let text = s.to_string();
        if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        source = s.source();
    }
    out
}

/// The start of an error body, as text, so a message stays readable.
pub(crate) fn snippet(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    let text = text.trim();
    match text.char_indices().nth(ERROR_BODY_LIMIT) {
        Some((cut, _)) => format!("{}…", &text[..cut]),
        None => text.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn endpoint<'a>(model: &'a str, limiter: &'a Arc<Semaphore>) -> Endpoint<'a> {
        Endpoint {
            base_url: "http://127.0.0.1:9/v1/",
            path: "/chat/completions",
            model,
            timeout: Duration::from_secs(1),
            limiter,
            retry: RetryPolicy::default(),
        }
    }

    #[test]
    fn an_adapter_without_a_model_is_a_config_error() {
        let limiter = Arc::new(Semaphore::new(1));
        let err = JsonPost::for_model(endpoint("  ", &limiter))
            .err()
            .map(|e| e.to_string());
        assert!(
            err.as_deref().is_some_and(|e| e.contains("no model named")),
            "{err:?}"
        );
        assert!(JsonPost::for_model(endpoint("gpt-4o", &limiter)).is_ok());
    }

    #[test]
    fn snippet_keeps_short_bodies_and_cuts_long_ones_on_a_char_boundary() {
        assert_eq!(snippet(b"  busy \n"), "busy");
        let long = "é".repeat(ERROR_BODY_LIMIT + 10);
        let cut = snippet(long.as_bytes());
        assert_eq!(cut.chars().count(), ERROR_BODY_LIMIT + 1);
        assert!(cut.ends_with('…'));
    }

    fn status(status: u16, body: &str) -> Failure {
        LlmError::Status {
            role: "policy".into(),
            endpoint: "http://127.0.0.1:1/v1/chat/completions".into(),
            status,
            body: body.into(),
        }
        .into()
    }

    #[test]
    fn a_refusal_of_list_content_is_a_vision_error_that_is_not_retried() {
        let llama = r#"{"error":{"code":500,"message":"can only concatenate str (not \"list\") to str","type":"server_error"}}"#;
        let refused = vision_refusal(status(500, llama));
        assert!(
            matches!(refused.error, LlmError::VisionRefused { status: 500, .. }),
            "{:?}",
            refused.error
        );
        assert!(!crate::llm::retry::is_retryable(&refused.error));
        let message = refused.error.to_string();
        assert!(
            message.starts_with("policy: ") && message.contains("vision = false in [policy]"),
            "{message}"
        );
        let ollama = vision_refusal(status(400, "model does not support images"));
        assert!(matches!(ollama.error, LlmError::VisionRefused { .. }));
        for (code, body) in [
            (400, r#"{"error":"messages.0.content must be a string"}"#),
            (422, r#"{"detail":"image_url parts are not supported"}"#),
            (415, "this model is not multimodal"),
        ] {
            assert!(
                matches!(
                    vision_refusal(status(code, body)).error,
                    LlmError::VisionRefused { .. }
                ),
                "{code} {body}"
            );
        }
    }

    #[test]
    fn other_failures_stay_as_they_are() {
        for (code, body) in [
            (429, "too many image requests"),
            (500, "out of memory"),
            (503, ""),
            // A gateway's error page, whatever words its markup holds.
            (
                502,
                r#"<html><head><meta content="text/html"></head><body>Bad Gateway: image list</body></html>"#,
            ),
            (
                500,
                r#"<html><meta content="width=device-width"><body>proxy error (images)</body></html>"#,
            ),
            // A too-long message is not a refusal of images.
            (
                400,
                r#"{"error":{"message":"Invalid 'messages[1].content': string too long.","type":"invalid_request_error"}}"#,
            ),
            (422, r#"{"detail":"the content list is empty"}"#),
        ] {
            let kept = vision_refusal(status(code, body));
            assert!(
                matches!(kept.error, LlmError::Status { status, .. } if status == code),
                "{code} {body}"
            );
        }
    }

    #[test]
    fn retry_after_ms_wins_over_retry_after() {
        let mut h = HeaderMap::new();
        h.insert(RETRY_AFTER, HeaderValue::from_static("5"));
        assert_eq!(retry_after(&h), Some(Duration::from_secs(5)));
        h.insert("retry-after-ms", HeaderValue::from_static("1500"));
        assert_eq!(retry_after(&h), Some(Duration::from_millis(1500)));
    }

    #[test]
    fn loopback_hosts_are_recognised() {
        for u in [
            "http://127.0.0.1:8000/v1",
            "http://localhost/v1",
            "http://[::1]:1/",
        ] {
            assert!(is_loopback(&url::Url::parse(u).expect("valid")), "{u}");
        }
        assert!(!is_loopback(
            &url::Url::parse("https://api.openai.com/v1").expect("valid")
        ));
    }

    #[test]
    fn endpoint_must_be_http() {
        let limiter = Arc::new(Semaphore::new(1));
        let err = JsonPost::new(
            "ftp://x/chat".into(),
            Duration::from_secs(1),
            Arc::clone(&limiter),
            RetryPolicy::default(),
        );
        assert!(matches!(err, Err(LlmError::Config(m)) if m.contains("http://")));
        assert!(matches!(
            JsonPost::new(
                "not a url".into(),
                Duration::from_secs(1),
                limiter,
                RetryPolicy::default()
            ),
            Err(LlmError::Config(_))
        ));
    }

    #[test]
    fn a_role_with_a_newline_is_a_config_error_not_a_panic() {
        let mut h = HeaderMap::new();
        assert!(matches!(
            insert_role(&mut h, "bad\nrole"),
            Err(LlmError::Config(_))
        ));
        insert_role(&mut h, "world_model").expect("plain role");
        assert_eq!(
            h.get(ROLE_HEADER).map(|v| v.as_bytes()),
            Some(&b"world_model"[..])
        );
    }
}
