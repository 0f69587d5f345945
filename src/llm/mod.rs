//! The model port: chat completions with text and images, and nothing else.
//!
//! The planner's roles know models only through [`ChatModel`]. Adapters:
//! `openai` (any OpenAI-compatible Chat Completions endpoint: OpenAI, vLLM,
//! Ollama, llama.cpp server, LM Studio, OpenRouter), `anthropic` (Messages),
//! `cassette` (record and replay by request hash), and the `scripted` server
//! that tests and benchmarks talk to over loopback.

pub mod anthropic;
pub mod cassette;
pub mod config;
mod gathered;
mod http;
pub mod limits;
pub mod openai;
pub mod params;
pub mod pricing;
pub mod retry;
pub mod scripted;
pub mod secret;

pub use anthropic::{Anthropic, AnthropicConfig};
pub use http::ROLE_HEADER;
pub use limits::ProviderLimits;
pub use openai::{NSupport, OpenAiCompatible, OpenAiConfig};
pub use pricing::Price;
pub use retry::{Backoff, RetryPolicy};
pub use secret::ApiKey;

use std::fmt;
use std::sync::Arc;
use std::time::Duration;

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Speaker {
    System,
    User,
    Assistant,
}

/// How closely a vision model should look at an image (OpenAI's `detail`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImageDetail {
    Low,
    High,
    #[default]
    Auto,
}

/// Image bytes shared between the many requests of one planning step:
/// screenshots are PNG, but a task's own images (VisualWebArena's) are often
/// JPEG, so the adapters label each by what its bytes are.
#[derive(Clone, PartialEq, Eq, Hash)]
pub struct Png(pub Arc<Vec<u8>>);

impl Png {
    /// The media type the bytes' signature names; PNG when none is known,
    /// as every screenshot is.
    pub fn media_type(&self) -> &'static str {
        media_type_of(&self.0)
    }
}

/// The image type a file's first bytes name (PNG, JPEG, GIF or WebP).
pub fn media_type_of(bytes: &[u8]) -> &'static str {
    match bytes {
        [0xFF, 0xD8, 0xFF, ..] => "image/jpeg",
        [b'G', b'I', b'F', b'8', ..] => "image/gif",
        [
            b'R',
            b'I',
            b'F',
            b'F',
            _,
            _,
            _,
            _,
            b'W',
            b'E',
            b'B',
            b'P',
            ..,
        ] => "image/webp",
        _ => "image/png",
    }
}

impl fmt::Debug for Png {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Png({} bytes)", self.0.len())
    }
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Part {
    Text(String),
    Image { png: Png, detail: ImageDetail },
}

#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Message {
    pub speaker: Speaker,
    pub parts: Vec<Part>,
}

impl Message {
    pub fn system(text: impl Into<String>) -> Message {
        Message {
            speaker: Speaker::System,
            parts: vec![Part::Text(text.into())],
        }
    }

    pub fn user(parts: Vec<Part>) -> Message {
        Message {
            speaker: Speaker::User,
            parts,
        }
    }

    /// The message's text parts, joined (images left out).
    pub fn text(&self) -> String {
        self.parts
            .iter()
            .filter_map(|p| match p {
                Part::Text(t) => Some(t.as_str()),
                Part::Image { .. } => None,
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// One chat completion request. `role` names the planner role asking
/// (`policy`, `refiner`, `world_model`, `reward`, ...): it goes into logs,
/// cassette misses and the `X-Dreamscope-Role` header, never into the prompt.
#[derive(Debug, Clone, PartialEq)]
pub struct ChatRequest {
    pub role: String,
    pub messages: Vec<Message>,
    /// Number of samples wanted.
    pub n: u32,
    pub temperature: Option<f32>,
    pub top_p: Option<f32>,
    pub max_tokens: Option<u32>,
    pub stop: Vec<String>,
}

impl ChatRequest {
    pub fn new(role: impl Into<String>, messages: Vec<Message>) -> ChatRequest {
        ChatRequest {
            role: role.into(),
            messages,
            n: 1,
            temperature: None,
            top_p: None,
            max_tokens: None,
            stop: Vec::new(),
        }
    }

    /// How many images the request carries (for the screenshot budget).
    pub fn image_count(&self) -> usize {
        self.messages
            .iter()
            .flat_map(|m| &m.parts)
            .filter(|p| matches!(p, Part::Image { .. }))
            .count()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Usage {
    pub input_tokens: u64,
    pub output_tokens: u64,
    /// Input tokens the provider served from its prompt cache, when it says.
    #[serde(default)]
    pub cached_input_tokens: u64,
}

impl std::ops::AddAssign for Usage {
    fn add_assign(&mut self, o: Usage) {
        self.input_tokens += o.input_tokens;
        self.output_tokens += o.output_tokens;
        self.cached_input_tokens += o.cached_input_tokens;
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct ChatResponse {
    /// One text per sample, in order; fewer than `n` if the provider gave fewer.
    pub choices: Vec<String>,
    pub usage: Usage,
    /// The model that answered, as the provider names it.
    pub model: String,
    /// Estimated cost in US dollars, when the model's prices are known.
    pub cost_usd: Option<f64>,
    /// Requests actually sent (more than one when `n` was split or retried).
    pub requests: u32,
    pub latency: Duration,
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum LlmError {
    #[error("{role}: no answer from {endpoint} within {}s", after.as_secs_f64())]
    Timeout {
        role: String,
        endpoint: String,
        after: Duration,
    },
    #[error("{role}: cannot reach {endpoint}: {reason}")]
    Connect {
        role: String,
        endpoint: String,
        reason: String,
    },
    #[error("{role}: {endpoint} answered {status}: {body}")]
    Status {
        role: String,
        endpoint: String,
        status: u16,
        body: String,
    },
    /// The server refused image parts or list-shaped content: a text-only model.
    #[error(
        "{role}: {endpoint} refused the screenshot ({status}: {body}); this model reads text only: write vision = false in [{role}] of models.toml"
    )]
    VisionRefused {
        role: String,
        endpoint: String,
        status: u16,
        body: String,
    },
    /// A well-formed answer with fewer choices than the request needed
    /// (none, or fewer than an `n` the server honours).
    #[error("{role}: {endpoint} answered {got} choices where {asked} were asked for")]
    FewerChoices {
        role: String,
        endpoint: String,
        asked: usize,
        got: usize,
    },
    #[error("{role}: the answer from {endpoint} is not a chat completion: {reason}")]
    Malformed {
        role: String,
        endpoint: String,
        reason: String,
    },
    #[error("{role}: the environment variable {var} holds no API key; set it, or use --offline")]
    MissingKey { role: String, var: String },
    #[error(
        "{role}: the cassette has no recorded answer for this request ({hash}); record it with a live model first"
    )]
    CassetteMiss { role: String, hash: String },
    #[error("{0}")]
    Config(String),
    #[error("{role}: cancelled")]
    Cancelled { role: String },
}

/// A chat model. Implementations bound every call in time, retry what is
/// worth retrying, and respect their provider's concurrency limit.
#[async_trait]
pub trait ChatModel: Send + Sync {
    /// `provider:model`, for session metadata and the status bar.
    fn id(&self) -> String;

    async fn complete(&self, request: &ChatRequest) -> Result<ChatResponse, LlmError>;

    /// [`ChatModel::complete`] with the number of HTTP requests it sent, which
    /// a failed call has too (every attempt counts in the run's usage). The
    /// default suits models that send nothing, or say it in their answer.
    async fn complete_counted(
        &self,
        request: &ChatRequest,
    ) -> (Result<ChatResponse, LlmError>, u32) {
        match self.complete(request).await {
            Ok(response) => {
                let sent = response.requests;
                (Ok(response), sent)
            }
            Err(e) => (Err(e), 0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_image_is_labelled_by_its_bytes_not_by_its_type_name() {
        let of = |b: &[u8]| Png(Arc::new(b.to_vec())).media_type();
        assert_eq!(of(&[0x89, b'P', b'N', b'G', 13, 10]), "image/png");
        assert_eq!(of(&[0xFF, 0xD8, 0xFF, 0xE0, 0, 16]), "image/jpeg");
        assert_eq!(of(b"GIF89a.."), "image/gif");
        assert_eq!(of(b"RIFF\x10\0\0\0WEBPVP8 "), "image/webp");
        assert_eq!(of(&[]), "image/png");
    }

    #[test]
    fn image_count_and_text_of_a_request() {
        let png = Png(Arc::new(vec![1, 2, 3]));
        let req = ChatRequest::new(
            "policy",
            vec![
                Message::system("sys"),
                Message::user(vec![
                    Part::Text("a".into()),
                    Part::Image {
                        png,
                        detail: ImageDetail::Auto,
                    },
                    Part::Text("b".into()),
                ]),
            ],
        );
        assert_eq!(req.image_count(), 1);
        assert_eq!(req.messages[1].text(), "a\nb");
    }
}
