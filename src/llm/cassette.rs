//! Record and replay model calls by request hash, so re-running a session
//! costs nothing until a request changes.
//!
//! A [`Cassette`] is a [`ChatModel`]. Replaying, it answers from a
//! [`CassetteFile`] and a request it has no answer for is
//! [`LlmError::CassetteMiss`], never a silent live call. Recording, it wraps
//! a live model: a hit still answers from the file, a miss asks the live
//! model and appends the answer at once.
//!
//! # File format
//!
//! JSON Lines, UTF-8, one recorded call per line, appended and flushed as
//! each answer arrives:
//!
//! ```json
//! {"hash":"<64 hex>","role":"policy","model":"gpt-4o",
//!  "request":{"n":20,"temperature":1.0,"top_p":0.95,"max_tokens":null,"stop":[],
//!             "messages":[{"speaker":"system","parts":[{"text":"You are…","chars":1532}]},
//!                         {"speaker":"user","parts":[{"image":"<sha256 of the PNG>","bytes":48211,"detail":"auto"}]}]},
//!  "response":{"choices":["…"],"usage":{"input_tokens":1200,"output_tokens":300,"cached_input_tokens":0},
//!              "model":"gpt-4o-2024-08-06"}}
//! ```
//!
//! (shown wrapped; each call is one line). `hash` is what replay matches on;
//! `request` is a compact, secret-free summary for people (texts cut to their
//! first 200 characters, images by digest) and is not read back. Unknown
//! fields are ignored, so later versions may add some.
//!
//! The hash is SHA-256 (hex) of a canonical JSON array: the format tag
//! [`HASH_FORMAT`], the role, the model name (the `model` of the role's
//! config, not the provider's answer), `n`, `temperature`, `top_p`,
//! `max_tokens`, `stop`, and every message's speaker and parts in order:
//! text exactly, an image as the SHA-256 of its bytes and its detail.
//! Floats enter as [`canonical_float`] text, so `1.0` and `1` agree.
//!
//! The same request may be recorded several times (sampling the same prompt
//! twice should give two answers, not one twice): the k-th time a run asks a
//! request it gets the k-th answer recorded for that hash. Replaying, asking
//! more often than was recorded is a miss; recording, it asks the live model.
//!
//! A last line cut short (a recorder killed mid-write: no final newline) is
//! skipped with a warning and overwritten by the next recording; a line that
//! does not parse anywhere else is an error naming its line number.
//!
//! Roles may share one file (the role is in the hash): open it once with
//! [`CassetteFile::open`] and give every role's [`Cassette`] the same `Arc`.
//! Two processes must not record into the same file at once.

use std::collections::HashMap;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard, Weak};
use std::time::Duration;

use crate::lock::lock;

use async_trait::async_trait;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};

use super::{
    ChatModel, ChatRequest, ChatResponse, ImageDetail, LlmError, Part, Png, Speaker, Usage,
};

/// Tags the canonical form; changing how requests are hashed changes it.
pub const HASH_FORMAT: &str = "dreamscope-cassette/1";

/// Characters of each text part kept in a line's request summary.
const PREVIEW_CHARS: usize = 200;

/// What a recorded call's answer keeps of a [`ChatResponse`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordedResponse {
    pub choices: Vec<String>,
    #[serde(default)]
    pub usage: Usage,
    pub model: String,
}

/// One line of a cassette file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordedCall {
    pub hash: String,
    pub role: String,
    pub model: String,
    /// A summary for people; replay never reads it.
    #[serde(default)]
    pub request: Value,
    pub response: RecordedResponse,
}

/// A float as hashed: the shortest text that reads back as the same `f32`,
/// without a trailing `.0` (so `1.0` and `1` agree) and with `-0` as `0`.
pub fn canonical_float(x: f32) -> String {
    if x == 0.0 {
        // Also catches -0.0, which equals 0.0.
        "0".to_string()
    } else {
        // Display never uses an exponent and prints 1.0 as "1".
        format!("{x}")
    }
}

fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in digest {
        s.push_str(&format!("{b:02x}"));
    }
    s
}

fn speaker_str(s: Speaker) -> &'static str {
    match s {
        Speaker::System => "system",
        Speaker::User => "user",
        Speaker::Assistant => "assistant",
    }
}

fn detail_str(d: ImageDetail) -> &'static str {
    match d {
        ImageDetail::Low => "low",
        ImageDetail::High => "high",
        ImageDetail::Auto => "auto",
    }
}

/// The text whose SHA-256 is [`request_hash`]: a JSON array, so every string
/// is escaped and no two requests can run together into the same text.
pub fn canonical_request(model: &str, request: &ChatRequest) -> String {
    canonical_with(model, request, &mut |png| sha256_hex(&png.0))
}

fn canonical_with(
    model: &str,
    request: &ChatRequest,
    image_digest: &mut dyn FnMut(&Png) -> String,
) -> String {
    let float = |x: Option<f32>| x.map_or(Value::Null, |x| Value::String(canonical_float(x)));
    let messages = messages_as(
        request,
        &mut |p| match p {
            Part::Text(t) => json!(["text", t]),
            Part::Image { png, detail } => {
                json!(["image", image_digest(png), detail_str(*detail)])
            }
        },
        |speaker, parts| json!([speaker, parts]),
    );
    json!([
        HASH_FORMAT,
        request.role,
        model,
        request.n,
        float(request.temperature),
        float(request.top_p),
        request.max_tokens,
        request.stop,
        messages,
    ])
    .to_string()
}

/// The request's messages in order, each `message(speaker, parts)` with its
/// parts as `part` writes them: the hashed text and the readers' account
/// differ only there.
fn messages_as(
    request: &ChatRequest,
    part: &mut dyn FnMut(&Part) -> Value,
    message: fn(&str, Vec<Value>) -> Value,
) -> Vec<Value> {
    request
        .messages
        .iter()
        .map(|m| {
            message(
                speaker_str(m.speaker),
                m.parts.iter().map(&mut *part).collect(),
            )
        })
        .collect()
}

/// The request's key in a cassette: hex SHA-256 of [`canonical_request`].
pub fn request_hash(model: &str, request: &ChatRequest) -> String {
    sha256_hex(canonical_request(model, request).as_bytes())
}

/// A compact, secret-free account of a request for the file's readers.
pub fn request_summary(
    request: &ChatRequest,
    image_digest: &mut dyn FnMut(&Png) -> String,
) -> Value {
    // Through the canonical text so 0.7 prints as 0.7, not 0.699999988.
    let float = |x: Option<f32>| {
        x.and_then(|x| canonical_float(x).parse::<f64>().ok())
            .map_or(Value::Null, |x| json!(x))
    };
    let messages = messages_as(
        request,
        &mut |p| match p {
            Part::Text(t) => {
                let preview: String = t.chars().take(PREVIEW_CHARS).collect();
                let cut = if preview.len() < t.len() { "…" } else { "" };
                json!({"text": format!("{preview}{cut}"), "chars": t.chars().count()})
            }
            Part::Image { png, detail } => json!({
                "image": image_digest(png),
                "bytes": png.0.len(),
                "detail": detail_str(*detail),
            }),
        },
        |speaker, parts| json!({"speaker": speaker, "parts": parts}),
    );
    json!({
        "n": request.n,
        "temperature": float(request.temperature),
        "top_p": float(request.top_p),
        "max_tokens": request.max_tokens,
        "stop": request.stop,
        "messages": messages,
    })
}

// ---------------------------------------------------------------------------
// The file.

/// The recorded answers of one cassette file, shared by every role using it.
pub struct CassetteFile {
    path: PathBuf,
    state: Mutex<FileState>,
}

#[derive(Default)]
struct FileState {
    answers: HashMap<String, Vec<RecordedResponse>>,
    /// How often this run has asked each hash: the next answer to give.
    asked: HashMap<String, usize>,
    writer: Option<File>,
    /// Where a cut-short last line starts; cut there before appending.
    truncate_to: Option<u64>,
    /// The file's last line is complete but lacks its newline.
    needs_newline: bool,
    recorded: usize,
}

fn config_err(path: &Path, what: impl std::fmt::Display) -> LlmError {
    LlmError::Config(format!("cassette {}: {what}", path.display()))
}

impl CassetteFile {
    /// Loads the file; a file that does not exist yet is an empty cassette
    /// (recording creates it, with its folder, at the first answer).
    pub fn open(path: impl Into<PathBuf>) -> Result<Arc<CassetteFile>, LlmError> {
        let path = path.into();
        let bytes = match fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(config_err(&path, format!("cannot be read: {e}"))),
        };
        let state = load(&path, &bytes)?;
        Ok(Arc::new(CassetteFile {
            path,
            state: Mutex::new(state),
        }))
    }

    /// Like [`CassetteFile::open`], but a missing file is an error: replaying
    /// from nothing would only miss.
    pub fn open_existing(path: impl Into<PathBuf>) -> Result<Arc<CassetteFile>, LlmError> {
        let path = path.into();
        if !path.exists() {
            return Err(config_err(
                &path,
                "does not exist; record one first with record_provider = \"openai\" (or \"anthropic\") in models.toml",
            ));
        }
        CassetteFile::open(path)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Recorded calls, from the file and from this run.
    pub fn len(&self) -> usize {
        self.lock().recorded
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn lock(&self) -> MutexGuard<'_, FileState> {
        // A panic while holding the lock leaves the maps consistent (each
        // update is a single insert or push), so a poisoned lock is usable.
        lock(&self.state)
    }

    /// The next recorded answer for `hash` in this run, if there is one.
    fn next_answer(&self, hash: &str) -> Option<RecordedResponse> {
        let mut st = self.lock();
        let k = st.asked.entry(hash.to_string()).or_insert(0);
        let i = *k;
        *k += 1;
        st.answers.get(hash).and_then(|a| a.get(i)).cloned()
    }

    /// Keeps a new answer and appends its line, flushed before returning.
    fn append(&self, call: RecordedCall) -> io::Result<()> {
        let mut st = self.lock();
        st.answers
            .entry(call.hash.clone())
            .or_default()
            .push(call.response.clone());
        st.recorded += 1;
        let mut line = serde_json::to_string(&call).map_err(io::Error::other)?;
        line.push('\n');
        if st.writer.is_none() {
            if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty()) {
                fs::create_dir_all(dir)?;
            }
            let file = OpenOptions::new()
                .create(true)
                .append(true)
                .open(&self.path)?;
            if let Some(len) = st.truncate_to.take() {
                file.set_len(len)?;
            }
            st.writer = Some(file);
        }
        if std::mem::take(&mut st.needs_newline) {
            line.insert(0, '\n');
        }
        let Some(file) = st.writer.as_mut() else {
            return Err(io::Error::other("the cassette writer was just opened"));
        };
        // One write per line under the lock: concurrent calls never interleave.
        file.write_all(line.as_bytes())?;
        file.flush()
    }
}

fn load(path: &Path, bytes: &[u8]) -> Result<FileState, LlmError> {
    let mut st = FileState::default();
    let ends_complete = bytes.last().is_none_or(|b| *b == b'\n');
    let mut offset = 0usize;
    let pieces: Vec<&[u8]> = bytes.split(|b| *b == b'\n').collect();
    let count = pieces.len();
    for (i, piece) in pieces.into_iter().enumerate() {
        let start = offset;
        offset += piece.len() + 1;
        let line_no = i + 1;
        let is_last = i + 1 == count;
        if piece.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        let parsed = std::str::from_utf8(piece)
            .map_err(|e| e.to_string())
            .and_then(|s| serde_json::from_str::<RecordedCall>(s).map_err(|e| e.to_string()))
            .and_then(|c| {
                if c.hash.len() == 64 && c.hash.bytes().all(|b| b.is_ascii_hexdigit()) {
                    Ok(c)
                } else {
                    Err("its hash is not 64 hex digits".to_string())
                }
            });
        match parsed {
            Ok(call) => {
                if is_last && !ends_complete {
                    st.needs_newline = true;
                }
                st.answers.entry(call.hash).or_default().push(call.response);
                st.recorded += 1;
            }
            Err(_) if is_last && !ends_complete => {
                tracing::warn!(
                    path = %path.display(),
                    line = line_no,
                    "skipping the cassette's last line: it was cut short (a recorder stopped mid-write)"
                );
                st.truncate_to = Some(start as u64);
            }
            Err(why) => {
                return Err(config_err(
                    path,
                    format!(
                        "line {line_no} is not a recorded call ({why}); fix or delete that line"
                    ),
                ));
            }
        }
    }
    Ok(st)
}

// ---------------------------------------------------------------------------
// The model.

/// Digests of recently seen screenshots: one planning step sends the same
/// `Arc`'d PNG in many requests, and hashing it each time would cost more
/// than the planner's whole step.
#[derive(Default)]
struct ImageDigests {
    recent: Mutex<Vec<(Weak<Vec<u8>>, String)>>,
}

const RECENT_IMAGES: usize = 16;

impl ImageDigests {
    fn digest(&self, png: &Png) -> String {
        let mut recent = lock(&self.recent);
        // A live Weak pointing at the same allocation is the same bytes (PNGs
        // are never mutated behind their Arc).
        if let Some((_, d)) = recent
            .iter()
            .find(|(w, _)| w.upgrade().is_some_and(|a| Arc::ptr_eq(&a, &png.0)))
        {
            return d.clone();
        }
        let d = sha256_hex(&png.0);
        recent.retain(|(w, _)| w.strong_count() > 0);
        if recent.len() >= RECENT_IMAGES {
            recent.remove(0);
        }
        recent.push((Arc::downgrade(&png.0), d.clone()));
        d
    }
}

/// A [`ChatModel`] that answers from a cassette file, and records misses
/// when it wraps a live model.
pub struct Cassette {
    file: Arc<CassetteFile>,
    model: String,
    inner: Option<Arc<dyn ChatModel>>,
    images: ImageDigests,
}

impl Cassette {
    /// Answers only from `file`; `model` is the role's configured model name,
    /// which is part of every hash.
    pub fn replay(file: Arc<CassetteFile>, model: impl Into<String>) -> Cassette {
        Cassette {
            file,
            model: model.into(),
            inner: None,
            images: ImageDigests::default(),
        }
    }

    /// Answers from `file` where it can and asks `inner` (recording its
    /// answer) where it cannot.
    pub fn record(
        file: Arc<CassetteFile>,
        model: impl Into<String>,
        inner: Arc<dyn ChatModel>,
    ) -> Cassette {
        Cassette {
            inner: Some(inner),
            ..Cassette::replay(file, model)
        }
    }

    pub fn is_recording(&self) -> bool {
        self.inner.is_some()
    }

    pub fn file(&self) -> &Arc<CassetteFile> {
        &self.file
    }

    /// The request's key, as [`request_hash`] computes it.
    pub fn hash(&self, request: &ChatRequest) -> String {
        let text = canonical_with(&self.model, request, &mut |png| self.images.digest(png));
        sha256_hex(text.as_bytes())
    }
}

#[async_trait]
impl ChatModel for Cassette {
    fn id(&self) -> String {
        match &self.inner {
            Some(inner) => format!("cassette:{}", inner.id()),
            None => format!("cassette:{}", self.model),
        }
    }

    async fn complete(&self, request: &ChatRequest) -> Result<ChatResponse, LlmError> {
        self.complete_counted(request).await.0
    }

    /// A recorded answer sends nothing; a live call counts what the live
    /// model sent, also when it failed.
    async fn complete_counted(
        &self,
        request: &ChatRequest,
    ) -> (Result<ChatResponse, LlmError>, u32) {
        let hash = self.hash(request);
        if let Some(answer) = self.file.next_answer(&hash) {
            let replayed = ChatResponse {
                choices: answer.choices,
                // The recorded usage, so token metrics survive a replay;
                // nothing was sent, so it cost nothing.
                usage: answer.usage,
                model: answer.model,
                cost_usd: Some(0.0),
                requests: 0,
                latency: Duration::ZERO,
            };
            return (Ok(replayed), 0);
        }
        let Some(inner) = &self.inner else {
            let miss = LlmError::CassetteMiss {
                role: request.role.clone(),
                hash,
            };
            return (Err(miss), 0);
        };
        let (response, sent) = inner.complete_counted(request).await;
        let response = match response {
            Ok(response) => response,
            Err(e) => return (Err(e), sent),
        };
        let call = RecordedCall {
            hash,
            role: request.role.clone(),
            model: self.model.clone(),
            request: request_summary(request, &mut |png| self.images.digest(png)),
            response: RecordedResponse {
                choices: response.choices.clone(),
                usage: response.usage,
                model: response.model.clone(),
            },
        };
        if let Err(e) = self.file.append(call) {
            // The answer is paid for and good: give it to the planner and say
            // loudly that the next run will have to ask again.
            tracing::error!(
                path = %self.file.path().display(),
                error = %e,
                "cannot append to the cassette; this answer is not recorded"
            );
        }
        (Ok(response), sent)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::Message;

    fn png(bytes: &[u8]) -> Png {
        Png(Arc::new(bytes.to_vec()))
    }

    fn request() -> ChatRequest {
        let mut r = ChatRequest::new(
            "world_model",
            vec![
                Message::system("You predict state changes."),
                Message::user(vec![
                    Part::Image {
                        png: png(&[137, 80, 78, 71, 1, 2, 3]),
                        detail: ImageDetail::High,
                    },
                    Part::Text("click [12]".into()),
                ]),
            ],
        );
        r.n = 3;
        r.temperature = Some(0.7);
        r.top_p = Some(0.95);
        r.max_tokens = Some(256);
        r.stop = vec!["\n\n".into()];
        r
    }

    #[test]
    fn the_same_request_hashes_the_same_across_runs_and_builds() {
        // Pinned: a change here invalidates every recorded cassette, so it
        // must come with a new HASH_FORMAT.
        assert_eq!(
            request_hash("gpt-4o", &request()),
            "05d01e92a44f3b0c1cd481497fa581226783a30feae5f5ec825f1706e02dc906"
        );
        assert_eq!(
            canonical_request("gpt-4o", &request()),
            r#"["dreamscope-cassette/1","world_model","gpt-4o",3,"0.7","0.95",256,["\n\n"],[["system",[["text","You predict state changes."]]],["user",[["image","cdf3cefe7ec6253d1cb4828ab654da6beb8a4727daac0c49dbf26bedf5887f79","high"],["text","click [12]"]]]]]"#
        );
    }

    #[test]
    fn every_hashed_field_changes_the_hash() {
        let base = request_hash("gpt-4o", &request());
        let mut changed: Vec<(&str, String)> = Vec::new();
        let mut with = |what: &'static str, f: &dyn Fn(&mut ChatRequest)| {
            let mut r = request();
            f(&mut r);
            changed.push((what, request_hash("gpt-4o", &r)));
        };
        with("role", &|r| r.role = "reward".into());
        with("n", &|r| r.n = 4);
        with("temperature", &|r| r.temperature = Some(0.8));
        with("temperature absent", &|r| r.temperature = None);
        with("top_p", &|r| r.top_p = Some(0.9));
        with("max_tokens", &|r| r.max_tokens = None);
        with("stop", &|r| r.stop.push("END".into()));
        with("speaker", &|r| r.messages[0].speaker = Speaker::User);
        with("text", &|r| {
            r.messages[1].parts[1] = Part::Text("click [13]".into())
        });
        with("image byte", &|r| {
            r.messages[1].parts[0] = Part::Image {
                png: png(&[137, 80, 78, 71, 1, 2, 4]),
                detail: ImageDetail::High,
            }
        });
        with("image detail", &|r| {
            if let Part::Image { detail, .. } = &mut r.messages[1].parts[0] {
                *detail = ImageDetail::Low;
            }
        });
        with("part order", &|r| r.messages[1].parts.reverse());
        with("message order", &|r| r.messages.reverse());
        with("text split", &|r| {
            r.messages[0].parts = vec![
                Part::Text("You predict ".into()),
                Part::Text("state changes.".into()),
            ]
        });
        changed.push(("model", request_hash("gpt-4o-mini", &request())));
        for (what, h) in &changed {
            assert_ne!(h, &base, "changing the {what} must change the hash");
        }
        let distinct: std::collections::BTreeSet<_> = changed.iter().map(|(_, h)| h).collect();
        assert_eq!(
            distinct.len(),
            changed.len(),
            "each change gives its own hash"
        );
    }

    #[test]
    fn floats_hash_by_canonical_text_so_one_and_one_point_zero_agree() {
        assert_eq!(canonical_float(1.0), "1");
        assert_eq!(
            canonical_float("1".parse().unwrap()),
            canonical_float("1.0".parse().unwrap())
        );
        assert_eq!(canonical_float(-0.0), "0");
        assert_eq!(canonical_float(0.7), "0.7");
        assert_eq!(
            canonical_float(0.7_f64 as f32),
            "0.7",
            "a config's f64 agrees with a literal"
        );
        let mut a = request();
        a.temperature = Some("1.0".parse().unwrap());
        let mut b = request();
        b.temperature = Some("1".parse().unwrap());
        assert_eq!(request_hash("m", &a), request_hash("m", &b));
        assert!(canonical_request("m", &a).contains(r#""1","0.95""#));
    }

    #[test]
    fn cached_image_digests_match_fresh_ones_and_never_outlive_their_bytes() {
        let file = Arc::new(CassetteFile {
            path: PathBuf::from("unused.jsonl"),
            state: Mutex::new(FileState::default()),
        });
        let cassette = Cassette::replay(file, "m");
        let r = request();
        assert_eq!(cassette.hash(&r), request_hash("m", &r));
        assert_eq!(
            cassette.hash(&r),
            request_hash("m", &r),
            "second time from the cache"
        );
        for i in 0..(RECENT_IMAGES as u8 + 4) {
            // Fresh allocations, possibly at a freed address: content decides.
            let mut r = request();
            r.messages[1].parts[0] = Part::Image {
                png: png(&[i, i, i]),
                detail: ImageDetail::High,
            };
            assert_eq!(cassette.hash(&r), request_hash("m", &r), "image {i}");
        }
    }

    #[test]
    fn the_request_summary_is_short_and_carries_no_image_bytes() {
        let mut r = request();
        r.messages[0] = Message::system("x".repeat(5000));
        let s = request_summary(&r, &mut |p| sha256_hex(&p.0));
        let first = &s["messages"][0]["parts"][0];
        assert_eq!(first["chars"], 5000);
        assert_eq!(
            first["text"].as_str().unwrap().chars().count(),
            PREVIEW_CHARS + 1
        );
        let image = &s["messages"][1]["parts"][0];
        assert_eq!(image["bytes"], 7);
        assert_eq!(image["detail"], "high");
        assert_eq!(image["image"].as_str().unwrap().len(), 64);
        assert_eq!(s["temperature"], json!(0.7));
        assert!(s.to_string().len() < 1000);
    }

    fn line(hash: char, choice: &str) -> String {
        serde_json::to_string(&RecordedCall {
            hash: hash.to_string().repeat(64),
            role: "policy".into(),
            model: "m".into(),
            request: Value::Null,
            response: RecordedResponse {
                choices: vec![choice.into()],
                usage: Usage::default(),
                model: "m-1".into(),
            },
        })
        .unwrap()
    }

    #[test]
    fn loading_skips_a_cut_short_last_line_and_remembers_where_it_starts() {
        let good = format!("{}\n", line('a', "one"));
        let text = format!("{good}{}", &line('b', "two")[..30]);
        let st = load(Path::new("c.jsonl"), text.as_bytes()).unwrap();
        assert_eq!(st.recorded, 1);
        assert_eq!(st.truncate_to, Some(good.len() as u64));
        assert!(!st.needs_newline);
    }

    #[test]
    fn loading_accepts_a_complete_last_line_without_its_newline() {
        let text = format!("{}\n\n{}", line('a', "one"), line('a', "two"));
        let st = load(Path::new("c.jsonl"), text.as_bytes()).unwrap();
        assert_eq!(st.recorded, 2);
        assert!(st.needs_newline);
        let answers = &st.answers[&"a".repeat(64)];
        assert_eq!(
            answers.len(),
            2,
            "repeated hashes keep every answer in order"
        );
        assert_eq!(answers[1].choices, ["two"]);
    }

    #[test]
    fn a_corrupt_line_before_the_last_is_an_error_naming_its_number() {
        let text = format!("{}\n{{not json\n{}\n", line('a', "one"), line('b', "two"));
        let err = load(Path::new("c.jsonl"), text.as_bytes()).err().unwrap();
        let LlmError::Config(m) = err else {
            panic!("{err:?}")
        };
        assert!(
            m.starts_with("cassette c.jsonl: line 2 is not a recorded call ("),
            "{m}"
        );
        assert!(m.ends_with("); fix or delete that line"), "{m}");
        // A corrupt last line that did end with its newline was not cut short.
        let text = format!("{}\n{{not json\n", line('a', "one"));
        assert!(load(Path::new("c.jsonl"), text.as_bytes()).is_err());
    }

    #[test]
    fn a_line_whose_hash_is_not_hex_is_an_error() {
        let text = line('a', "one").replace(&"a".repeat(64), "xyz") + "\n";
        let Err(LlmError::Config(m)) = load(Path::new("c.jsonl"), text.as_bytes()) else {
            panic!()
        };
        assert_eq!(
            m,
            "cassette c.jsonl: line 1 is not a recorded call (its hash is not 64 hex digits); fix or delete that line"
        );
    }
}
