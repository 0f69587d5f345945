//! The one masking layer in front of every output: the journal, stdout and
//! stderr, the log file, the exports and the inspector. Secrets are API keys,
//! Authorization headers, credentials in URLs (userinfo), and what is typed
//! into password fields, by `type` or by key presses.
//!
//! The browser already masks password values in observations; what remains
//! is the *action* `type [id] [secret]` into a password field, or `press [x]`
//! while one has focus, which appears in candidates, imagined steps,
//! decisions, step reports and the raw model answers of call records, and
//! the secret itself wherever a model repeats it. The [`Masker`] knows which
//! ids are password fields (from the last two observed steps: a step's report
//! arrives after the next page was observed), learns a secret from any
//! `type [id] [...]` into one of them, and replaces every later occurrence of
//! a learned secret. A secret shorter than [`MIN_LITERAL`] characters is
//! masked inside actions only: replacing every "a" in a journal would destroy
//! it. Text that reached an output before the secret was first typed (the
//! task, if the task spells out the password) is not rewritten: give
//! passwords to the agent some other way.

use std::collections::{BTreeMap, HashSet};
use std::sync::{Arc, RwLock, RwLockReadGuard, RwLockWriteGuard};

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

use crate::lock;
use crate::planner::PlanEvent;

/// What a masked secret reads as; the action grammar reads a masked key
/// press back, so a masked journal still opens.
pub const MASK: &str = crate::domain::grammar::MASKED_KEY;

/// Secrets shorter than this are masked in actions but not everywhere.
pub const MIN_LITERAL: usize = 3;

/// How many of the latest observed steps decide which fields are password
/// fields: a step's report arrives after the next page was observed.
const STEPS_KEPT: usize = 2;

/// The password fields of one observed page.
#[derive(Debug, Default, Clone)]
struct Fields {
    ids: HashSet<u32>,
    /// The element that has focus is a password field: key presses type into it.
    focused: bool,
    /// A prompt open on the page asks for a password, a PIN or the like:
    /// the text of `accept_dialog [text]` answers it and is a secret.
    secret_prompt: bool,
}

/// What one run's pages say: kept per run, as runs that share secrets
/// (a benchmark's parallel tasks) number their steps each from 1.
#[derive(Default)]
struct Pages {
    /// By step, the latest [`STEPS_KEPT`] only.
    by_step: BTreeMap<u32, Fields>,
    /// What executed key presses have typed into the focused password field
    /// so far: a secret as a whole (a form body or a model may repeat it).
    typing: String,
}

impl Pages {
    fn is_password(&self, id: u32) -> bool {
        self.by_step.values().any(|p| p.ids.contains(&id))
    }

    fn password_focused(&self) -> bool {
        self.by_step.values().any(|p| p.focused)
    }

    fn secret_prompt(&self) -> bool {
        self.by_step.values().any(|p| p.secret_prompt)
    }
}

/// Words of a prompt's message that ask for something secret.
const SECRET_ASKS: [&str; 8] = [
    "password",
    "passcode",
    "passphrase",
    "pin",
    "secret",
    "token",
    "security code",
    "one-time code",
];

/// Whether an observation's dialog (as JSON) is a prompt that asks for a
/// secret: "Enter your PIN", "Password:". Whole words only, so "pinned" or
/// "spinning" ask for nothing.
fn asks_secret(dialog: &Value) -> bool {
    if dialog.get("kind").and_then(Value::as_str) != Some("prompt") {
        return false;
    }
    let message = dialog
        .get("message")
        .and_then(Value::as_str)
        .unwrap_or_default()
        .to_lowercase();
    let words: Vec<&str> = message
        .split(|c: char| !(c.is_alphanumeric() || c == '-'))
        .filter(|w| !w.is_empty())
        .collect();
    let spaced = format!(" {} ", words.join(" "));
    SECRET_ASKS
        .iter()
        .any(|ask| spaced.contains(&format!(" {ask} ")))
        || words.iter().any(|w| w.starts_with("password"))
}

#[derive(Default)]
struct Known {
    /// Learned and given secrets, longest first (so a secret containing
    /// another is replaced whole).
    secrets: Vec<String>,
    /// Keys once pressed into a password field: masked in every later
    /// `press`, since the history of later steps repeats them when the
    /// field is long gone (a search box's `press [e]` is masked too then).
    pressed: HashSet<String>,
}

/// One masking layer for every output of a process. Clones share what they
/// know: a key added or a password learned through one clone is masked by
/// all of them, so the journal, the terminal, the log and the inspector
/// cannot disagree about what is secret. [`Masker::for_run`] gives a run
/// its own view of its pages while sharing the secrets.
#[derive(Default, Clone)]
pub struct Masker {
    known: Arc<RwLock<Known>>,
    pages: Arc<RwLock<Pages>>,
}

impl std::fmt::Debug for Masker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never the secrets themselves.
        f.debug_struct("Masker")
            .field("secrets", &self.read().secrets.len())
            .finish_non_exhaustive()
    }
}

impl Masker {
    pub fn new() -> Masker {
        Masker::default()
    }

    // A writer that panicked left the sets whole (every update is one
    // insert or replace), so a poisoned lock is still safe to use.
    fn read(&self) -> RwLockReadGuard<'_, Known> {
        lock::read(&self.known)
    }

    fn write(&self) -> RwLockWriteGuard<'_, Known> {
        lock::write(&self.known)
    }

    fn pages(&self) -> RwLockReadGuard<'_, Pages> {
        lock::read(&self.pages)
    }

    fn pages_mut(&self) -> RwLockWriteGuard<'_, Pages> {
        lock::write(&self.pages)
    }

    /// A masker for one more run beside others: the same secrets (learned by
    /// any run, masked in all), its own password fields and typing.
    pub fn for_run(&self) -> Masker {
        Masker {
            known: Arc::clone(&self.known),
            pages: Arc::default(),
        }
    }

    /// A value that must never be written (an API key): masked everywhere.
    pub fn add_secret(&self, secret: &str) {
        let s = secret.trim();
        if s.is_empty() || s == MASK {
            return;
        }
        let mut known = self.write();
        if !known.secrets.iter().any(|k| k == s) {
            known.secrets.push(s.to_string());
            known.secrets.sort_by_key(|k| std::cmp::Reverse(k.len()));
        }
    }

    /// Learns the password of a URL's userinfo (`scheme://user:password@host`),
    /// as written and percent-decoded, so it is masked even where it appears
    /// outside the URL. The userinfo of every URL is masked anyway.
    pub fn add_url(&self, url: &str) {
        let Ok(parsed) = url::Url::parse(url.trim()) else {
            return;
        };
        let Some(password) = parsed.password() else {
            return;
        };
        let decoded = percent_decode(password);
        for p in [password, decoded.as_str()] {
            if p.len() >= MIN_LITERAL {
                self.add_secret(p);
            }
        }
    }

    /// Takes in the observation of step `step` (as JSON): its password fields
    /// become the current ones, and their values are masked in place. The
    /// same step taken in twice (by two outputs) counts once.
    pub fn observe(&self, step: u32, observation: &mut Value) {
        let mut fields = Fields::default();
        if let Some(elements) = observation
            .get_mut("elements")
            .and_then(Value::as_array_mut)
        {
            for e in elements {
                if e.get("input_type").and_then(Value::as_str) != Some("password") {
                    continue;
                }
                if let Some(id) = e.get("id").and_then(Value::as_u64) {
                    fields.ids.insert(id as u32);
                }
                if e.get("focused").and_then(Value::as_bool) == Some(true) {
                    fields.focused = true;
                }
                if let Some(v) = e.get_mut("value")
                    && v.as_str().is_some_and(|s| !s.is_empty())
                {
                    *v = Value::String(MASK.into());
                }
            }
        }
        fields.secret_prompt = observation.get("dialog").is_some_and(asks_secret);
        let mut pages = self.pages_mut();
        if !fields.focused {
            // The field lost focus: what was typed into it is complete.
            pages.typing.clear();
        }
        pages.by_step.insert(step, fields);
        while pages.by_step.len() > STEPS_KEPT {
            pages.by_step.pop_first();
        }
    }

    /// Learns the secrets typed in `value`, then masks every string in it.
    pub fn scrub_value(&self, value: &mut Value) {
        walk(value, &mut |s| self.learn(s));
        walk(value, &mut |s| {
            let masked = self.scrub(s);
            if masked != *s {
                *s = masked;
            }
        });
    }

    /// `value` as it may be shown: through JSON, masked, and back. `None`
    /// when the masked form no longer reads as a `T` (then show nothing).
    pub fn mask<T: Serialize + DeserializeOwned>(&self, value: &T) -> Option<T> {
        let mut json = serde_json::to_value(value).ok()?;
        self.scrub_value(&mut json);
        serde_json::from_value(json).ok()
    }

    /// An event as every output may show it. An observation is taken in
    /// (its password fields noted) and keeps its screenshots, which are
    /// pictures, not text.
    pub fn mask_event(&self, event: &PlanEvent) -> PlanEvent {
        let masked = serde_json::to_value(event).ok().and_then(|mut json| {
            if let (PlanEvent::Observed { step, .. }, Some(obs)) =
                (event, json.get_mut("observation"))
            {
                self.observe(*step, obs);
            }
            self.scrub_value(&mut json);
            serde_json::from_value::<PlanEvent>(json).ok()
        });
        match masked {
            Some(PlanEvent::Observed {
                step,
                mut observation,
            }) => {
                if let PlanEvent::Observed { observation: o, .. } = event {
                    observation.screenshot.clone_from(&o.screenshot);
                    observation.som_screenshot.clone_from(&o.som_screenshot);
                }
                PlanEvent::Observed { step, observation }
            }
            Some(other) => other,
            None => PlanEvent::Error {
                stage: crate::planner::event::ErrorStage::Mask,
                message: "an event could not be masked and is not shown".into(),
            },
        }
    }

    /// Takes in an action the browser executed: what a key press typed while
    /// a password field had focus adds up, and the text so far becomes a
    /// secret. Called once per execution (by the journal writer), as the
    /// keys would otherwise count twice.
    pub fn executed(&self, action: &crate::domain::Action) {
        let crate::domain::Action::Press { keys } = action else {
            return;
        };
        let mut pages = self.pages_mut();
        if !pages.password_focused() {
            return;
        }
        let key = keys.strip_prefix("Shift+").unwrap_or(keys);
        let before = pages.typing.clone();
        match key {
            "Backspace" => {
                pages.typing.pop();
            }
            "Space" => pages.typing.push(' '),
            k if k.chars().count() == 1 => pages.typing.push_str(k),
            _ => return,
        }
        let typed = pages.typing.clone();
        drop(pages);
        // The shorter text typed before is part of this one: replace it.
        if before.len() >= MIN_LITERAL {
            self.write().secrets.retain(|s| *s != before);
        }
        if typed.len() >= MIN_LITERAL {
            self.add_secret(&typed);
        }
    }

    /// Records the text of each `type [id] [text]` into a password field,
    /// and each key pressed while one has focus.
    pub fn learn(&self, text: &str) {
        let keys: Vec<String> = {
            let pages = self.pages();
            let known = self.read();
            if pages.password_focused() {
                pressed_spans(text)
                    .into_iter()
                    .map(|(start, end)| &text[start..end])
                    .filter(|k| types_text(k) && *k != MASK && !known.pressed.contains(*k))
                    .map(str::to_string)
                    .collect()
            } else {
                Vec::new()
            }
        };
        if !keys.is_empty() {
            self.write().pressed.extend(keys);
        }
        let found: Vec<String> = {
            let pages = self.pages();
            let known = self.read();
            let answers = if pages.secret_prompt() {
                answer_spans(text)
            } else {
                Vec::new()
            };
            typed_spans(text)
                .into_iter()
                .filter(|(id, _, _)| pages.is_password(*id))
                .map(|(_, start, end)| (start, end))
                .chain(answers)
                .map(|(start, end)| text[start..end].to_string())
                .filter(|secret| secret.len() >= MIN_LITERAL && secret != MASK)
                .filter(|secret| !known.secrets.contains(secret))
                .collect()
        };
        for secret in found {
            self.add_secret(&secret);
        }
    }

    /// `text` with secrets, keys and credentials masked: the text of a
    /// `type` into a password field, a key pressed while a password field
    /// has focus, every known secret, and credentials in headers and URLs.
    pub fn scrub(&self, text: &str) -> String {
        // Pages before secrets, here and everywhere both are held.
        let pages = self.pages();
        let known = self.read();
        let mut spans: Vec<(usize, usize)> = typed_spans(text)
            .into_iter()
            .filter(|(id, start, end)| pages.is_password(*id) && &text[*start..*end] != MASK)
            .map(|(_, start, end)| (start, end))
            .collect();
        if pages.secret_prompt() {
            spans.extend(
                answer_spans(text)
                    .into_iter()
                    .filter(|(start, end)| &text[*start..*end] != MASK),
            );
            spans.sort_unstable();
        }
        let focused = pages.password_focused();
        if focused || !known.pressed.is_empty() {
            spans.extend(pressed_spans(text).into_iter().filter(|(start, end)| {
                let keys = &text[*start..*end];
                (focused && types_text(keys)) || known.pressed.contains(keys)
            }));
            spans.sort_unstable();
        }
        let mut out = String::with_capacity(text.len());
        let mut last = 0;
        for (start, end) in spans {
            if start < last {
                continue;
            }
            out.push_str(&text[last..start]);
            out.push_str(MASK);
            last = end;
        }
        out.push_str(&text[last..]);
        for s in &known.secrets {
            if out.contains(s.as_str()) {
                out = out.replace(s.as_str(), MASK);
            }
        }
        scrub_credentials(&out)
    }
}

/// `%XX` escapes decoded (as a URL's userinfo holds them); invalid escapes kept.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && let Some(byte) = s
                .get(i + 1..i + 3)
                .and_then(|h| u8::from_str_radix(h, 16).ok())
        {
            out.push(byte);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Whether pressing `keys` types a character (into the focused field):
/// one character, with Shift or alone, or Space. Named keys (Enter, Tab,
/// arrows) and shortcuts (Control+a) type nothing and stay readable.
fn types_text(keys: &str) -> bool {
    let key = keys.strip_prefix("Shift+").unwrap_or(keys);
    key.chars().count() == 1 || key.eq_ignore_ascii_case("space")
}

/// Byte spans of the keys of every `press [keys]` in `s` (any case).
fn pressed_spans(s: &str) -> Vec<(usize, usize)> {
    let bytes = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(p) = find_ci(&bytes[i..], b"press [") {
        let start = i + p + 7;
        // The keys run to the next `]`; `]` itself is a key, written `[]]`.
        let end = if bytes.get(start) == Some(&b']') && bytes.get(start + 1) == Some(&b']') {
            start + 1
        } else {
            bytes[start..]
                .iter()
                .position(|&b| b == b']')
                .map_or(bytes.len(), |q| start + q)
        };
        if end > start {
            out.push((start, end));
        }
        i = end.max(start);
    }
    out
}

/// Byte spans of the text of every `accept_dialog [text]` in `s` (any case).
fn answer_spans(s: &str) -> Vec<(usize, usize)> {
    let bytes = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(p) = find_ci(&bytes[i..], b"accept_dialog [") {
        let start = i + p + 15;
        // The text runs to the next `]` (the grammar's closing bracket).
        let end = bytes[start..]
            .iter()
            .position(|&b| b == b']')
            .map_or(bytes.len(), |q| start + q);
        if end > start {
            out.push((start, end));
        }
        i = end.max(start);
    }
    out
}

fn walk(value: &mut Value, f: &mut dyn FnMut(&mut String)) {
    match value {
        Value::String(s) => f(s),
        Value::Array(items) => items.iter_mut().for_each(|v| walk(v, f)),
        Value::Object(map) => map.values_mut().for_each(|v| walk(v, f)),
        _ => {}
    }
}

/// Byte spans of the text of every `type [id] [text]` in `s` (any case),
/// with the id.
fn typed_spans(s: &str) -> Vec<(u32, usize, usize)> {
    let bytes = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(p) = find_ci(&bytes[i..], b"type [") {
        let mut j = i + p + 6;
        let digits = j;
        while j < bytes.len() && bytes[j].is_ascii_digit() {
            j += 1;
        }
        let id = s[digits..j].parse::<u32>().ok();
        i = j.max(i + p + 1);
        let Some(id) = id else { continue };
        if !bytes[j..].starts_with(b"] [") {
            continue;
        }
        let start = j + 3;
        // The text runs to the next `]` (the grammar's closing bracket).
        let end = bytes[start..]
            .iter()
            .position(|&b| b == b']')
            .map_or(bytes.len(), |q| start + q);
        out.push((id, start, end));
        i = end;
    }
    out
}

fn find_ci(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len())
        .position(|w| w.eq_ignore_ascii_case(needle))
}

/// Masks `Authorization: ...` to the end of the line, `Bearer <token>`,
/// `sk-...`-style keys and `user:password@` in URLs.
fn scrub_credentials(text: &str) -> String {
    let text = &scrub_form_bodies(text);
    let lower = text.to_ascii_lowercase();
    if !(lower.contains("authorization")
        || lower.contains("bearer ")
        || text.contains("sk-")
        || text.contains('@'))
    {
        return text.to_string();
    }
    let mut out = String::with_capacity(text.len());
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        let rest = &lower[i..];
        if rest.starts_with("authorization:") || rest.starts_with("authorization\":") {
            let skip = rest.find(':').map_or(0, |c| c + 1);
            out.push_str(&text[i..i + skip]);
            i += skip;
            // Spaces and a quote that opens the value stay.
            while i < b.len() && matches!(b[i], b' ' | b'"') {
                out.push(b[i] as char);
                i += 1;
            }
            // The value runs to the end of the line, or of the JSON string
            // it is in: a JSON line stays JSON.
            let start = i;
            while i < b.len() && !matches!(b[i], b'\n' | b'\r' | b'"' | b'\\' | b',' | b'}') {
                i += 1;
            }
            if i > start {
                out.push_str(MASK);
            }
            continue;
        }
        if rest.starts_with("bearer ") {
            out.push_str(&text[i..i + 7]);
            i += 7;
            let start = i;
            while i < b.len() && is_token_byte(b[i]) {
                i += 1;
            }
            if i > start {
                out.push_str(MASK);
            }
            continue;
        }
        if rest.starts_with("sk-") && (i == 0 || !is_token_byte(b[i - 1])) {
            let mut j = i + 3;
            while j < b.len() && is_token_byte(b[j]) {
                j += 1;
            }
            if j - i >= 20 {
                out.push_str(MASK);
                i = j;
                continue;
            }
        }
        if rest.starts_with("://") {
            // scheme://userinfo@host: a user name alone can be a token, so
            // the whole userinfo goes, not just the password.
            let j = i + 3;
            let tail = &text[j..];
            let stop = tail
                .find(|c: char| {
                    matches!(c, '/' | '?' | '#' | '"' | '\'' | '<' | '>') || c.is_whitespace()
                })
                .unwrap_or(tail.len());
            if let Some(at) = tail[..stop].rfind('@')
                && at > 0
                && &tail[..at] != MASK
            {
                out.push_str("://");
                out.push_str(MASK);
                i = j + at;
                continue;
            }
        }
        // Advance one whole character.
        let ch_len = text[i..].chars().next().map_or(1, char::len_utf8);
        out.push_str(&text[i..i + ch_len]);
        i += ch_len;
    }
    out
}

/// The bodies a browser sent, as DevTools traces quote them (`"postData"`,
/// and `"postDataEntries"` in base64): a form body holds whatever was typed
/// into the form, password fields included, in encodings a literal match
/// would miss.
fn scrub_form_bodies(text: &str) -> String {
    if !text.contains("\"postData") {
        return text.to_string();
    }
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(at) = rest.find("\"postData") {
        let (head, tail) = rest.split_at(at);
        out.push_str(head);
        // The key, its colon, then a string or an array.
        let Some(colon) = tail.find(':') else {
            out.push_str(tail);
            return out;
        };
        out.push_str(&tail[..=colon]);
        let value = &tail[colon + 1..];
        let end = match value.as_bytes().first() {
            Some(b'"') => json_string_end(value),
            Some(b'[') => value.find(']').map(|i| i + 1),
            _ => None,
        };
        match end {
            Some(end) => {
                out.push('"');
                out.push_str(MASK);
                out.push('"');
                rest = &value[end..];
            }
            None => rest = value,
        }
    }
    out.push_str(rest);
    out
}

/// The end (exclusive) of the JSON string `s` starts with, escapes skipped.
fn json_string_end(s: &str) -> Option<usize> {
    let b = s.as_bytes();
    let mut i = 1;
    while i < b.len() {
        match b[i] {
            b'\\' => i += 2,
            b'"' => return Some(i + 1),
            _ => i += 1,
        }
    }
    None
}

fn is_token_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.' | b'~' | b'+' | b'/' | b'=')
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn typed_passwords_are_learned_and_masked_everywhere() {
        let m = Masker::new();
        let mut obs = json!({"elements": [
            {"id": 4, "role": "textbox", "name": "User", "value": "emma"},
            {"id": 5, "role": "textbox", "name": "Password", "input_type": "password", "value": "xx"}
        ]});
        m.observe(1, &mut obs);
        assert_eq!(obs["elements"][1]["value"], MASK);
        assert_eq!(obs["elements"][0]["value"], "emma");
        let mut event = json!({"a": "type [5] [hunter22] [1]", "b": "the field shows hunter22", "c": "type [4] [emma] [0]"});
        m.scrub_value(&mut event);
        assert_eq!(event["a"], "type [5] [********] [1]");
        assert_eq!(event["b"], "the field shows ********");
        assert_eq!(event["c"], "type [4] [emma] [0]", "other fields are kept");
        // Learned secrets stay masked after the next observations.
        m.observe(2, &mut json!({"elements": []}));
        m.observe(3, &mut json!({"elements": []}));
        assert_eq!(m.scrub("echo hunter22"), "echo ********");
        assert_eq!(
            m.scrub("type [5] [other] [0]"),
            "type [5] [other] [0]",
            "field 5 is no password field on the latest pages"
        );
    }

    #[test]
    fn the_answer_to_a_prompt_asking_for_a_pin_is_learned_and_masked_everywhere() {
        let m = Masker::new();
        let mut obs =
            json!({"elements": [], "dialog": {"kind": "prompt", "message": "Enter your PIN"}});
        m.observe(1, &mut obs);
        let mut event = json!({"a": "accept_dialog [4821]", "b": "I typed 4821 as asked"});
        m.scrub_value(&mut event);
        assert_eq!(event["a"], "accept_dialog [********]");
        assert_eq!(event["b"], "I typed ******** as asked");
        // The history described later, when the prompt is long gone.
        m.observe(2, &mut json!({"elements": []}));
        m.observe(3, &mut json!({"elements": []}));
        assert_eq!(
            m.scrub("1. accept_dialog [4821] -> ok"),
            "1. accept_dialog [********] -> ok"
        );
    }

    #[test]
    fn only_prompts_that_ask_for_a_secret_have_secret_answers() {
        let asks =
            |kind: &str, message: &str| asks_secret(&json!({"kind": kind, "message": message}));
        assert!(asks("prompt", "Password:"));
        assert!(asks("prompt", "Enter the security code we sent you"));
        assert!(asks("prompt", "API token?"));
        assert!(!asks("prompt", "New name for your saved search:"));
        assert!(!asks("prompt", "Which listing should stay pinned?"));
        assert!(!asks("confirm", "Forget your password?"));
        let m = Masker::new();
        m.observe(
            1,
            &mut json!({"elements": [], "dialog": {"kind": "prompt", "message": "New name:"}}),
        );
        assert_eq!(m.scrub("accept_dialog [Bikes]"), "accept_dialog [Bikes]");
    }

    #[test]
    fn the_same_step_observed_by_two_outputs_counts_once() {
        let m = Masker::new();
        let page = json!({"elements": [{"id": 7, "input_type": "password"}]});
        m.observe(1, &mut page.clone());
        m.observe(2, &mut json!({"elements": []}));
        // The inspector and the journal each take in step 2.
        m.observe(2, &mut json!({"elements": []}));
        assert_eq!(m.scrub("type [7] [abc123] [0]"), "type [7] [********] [0]");
    }

    #[test]
    fn keys_pressed_while_a_password_field_has_focus_are_masked() {
        let m = Masker::new();
        assert_eq!(m.scrub("press [e]"), "press [e]", "no password field yet");
        m.observe(
            1,
            &mut json!({"elements": [{"id": 3, "input_type": "password", "focused": true}]}),
        );
        for (text, masked) in [
            ("press [e]", "press [********]"),
            ("chose press [Shift+Q] then", "chose press [********] then"),
            ("press [Space]", "press [********]"),
            ("press []]", "press [********]"),
            ("press [Enter]", "press [Enter]"),
            ("press [Tab]", "press [Tab]"),
            ("press [Control+a]", "press [Control+a]"),
        ] {
            assert_eq!(m.scrub(text), masked, "{text}");
        }
        // Focus elsewhere on the next two pages: other keys read again,
        // and a key pressed into the field stays masked (later steps'
        // history repeats it).
        m.learn("press [e]");
        m.observe(
            2,
            &mut json!({"elements": [{"id": 3, "input_type": "password"}]}),
        );
        m.observe(
            3,
            &mut json!({"elements": [{"id": 3, "input_type": "password"}]}),
        );
        assert_eq!(m.scrub("press [x]"), "press [x]");
        assert_eq!(m.scrub("1. press [e]"), "1. press [********]");
    }

    #[test]
    fn executed_presses_into_a_password_field_add_up_to_a_secret() {
        let m = Masker::new();
        m.observe(
            1,
            &mut json!({"elements": [{"id": 3, "input_type": "password", "focused": true}]}),
        );
        for k in ["p", "w", "x", "Backspace", "Shift+Z", "9", "Enter"] {
            m.executed(&crate::domain::Action::Press { keys: k.into() });
        }
        assert_eq!(m.scrub("body password=pwZ9&x"), "body password=********&x");
        assert_eq!(
            m.scrub("pwx"),
            "pwx",
            "an earlier, shorter text is no secret"
        );
    }

    #[test]
    fn form_bodies_in_devtools_traces_are_masked() {
        let m = Masker::new();
        let line = r#"{"request":{"postData":"user=a&password=q\"x","hasPostData":true,"postDataEntries":[{"bytes":"dXNlcj1h"}],"x":1}}"#;
        assert_eq!(
            m.scrub(line),
            r#"{"request":{"postData":"********","hasPostData":true,"postDataEntries":"********","x":1}}"#
        );
    }

    #[test]
    fn clones_share_what_they_know() {
        let a = Masker::new();
        let b = a.clone();
        a.add_secret("key-of-the-run-1234");
        assert_eq!(b.scrub("x key-of-the-run-1234"), "x ********");
        b.observe(
            1,
            &mut json!({"elements": [{"id": 2, "input_type": "password"}]}),
        );
        b.learn("type [2] [s3cret-pw] [1]");
        assert_eq!(a.scrub("said s3cret-pw"), "said ********");
        assert!(
            !format!("{a:?}").contains("key-of-the-run"),
            "Debug hides secrets"
        );
    }

    #[test]
    fn runs_side_by_side_share_secrets_but_not_their_pages() {
        let shared = Masker::new();
        let (a, b) = (shared.for_run(), shared.for_run());
        a.observe(
            3,
            &mut json!({"elements": [{"id": 7, "input_type": "password"}]}),
        );
        // Run b's step 3 has no password field; run a's still counts.
        b.observe(3, &mut json!({"elements": []}));
        assert_eq!(a.scrub("type [7] [pw-of-a] [1]"), "type [7] [********] [1]");
        assert_eq!(b.scrub("type [7] [emma] [0]"), "type [7] [emma] [0]");
        a.learn("type [7] [pw-of-a] [1]");
        assert_eq!(
            b.scrub("b saw pw-of-a"),
            "b saw ********",
            "secrets are shared"
        );
        assert_eq!(shared.scrub("pw-of-a"), MASK);
    }

    #[test]
    fn url_userinfo_is_masked_and_its_password_learned() {
        let m = Masker::new();
        assert_eq!(
            m.scrub("http://bob:pw@example.com/v1"),
            "http://********@example.com/v1"
        );
        assert_eq!(
            m.scrub("GET https://token123@host:8080?x=a@b"),
            "GET https://********@host:8080?x=a@b",
            "a user name alone is masked; an @ in the query is not userinfo"
        );
        assert_eq!(
            m.scrub("see http://example.com/a@b"),
            "see http://example.com/a@b"
        );
        assert_eq!(
            m.scrub("\"url\":\"http://u:p@h/\""),
            "\"url\":\"http://********@h/\""
        );
        m.add_url("http://admin:p%40ss-word@127.0.0.1:9/v1");
        assert_eq!(
            m.scrub("p@ss-word and p%40ss-word"),
            "******** and ********"
        );
        assert_eq!(
            m.scrub(&m.scrub("http://a:b@h")),
            "http://********@h",
            "idempotent"
        );
    }

    #[test]
    fn keys_headers_and_url_credentials_are_masked() {
        let m = Masker::new();
        assert_eq!(
            m.scrub("Authorization: Bearer abc.def\nnext"),
            "Authorization: ********\nnext"
        );
        assert_eq!(m.scrub("use Bearer tok123 now"), "use Bearer ******** now");
        let line =
            r#"{"a":"Authorization: Basic dXNlcg==","b":{"authorization":"Bearer t"},"c":1}"#;
        let masked = m.scrub(line);
        assert_eq!(
            masked,
            r#"{"a":"Authorization: ********","b":{"authorization":"********"},"c":1}"#
        );
        assert!(serde_json::from_str::<Value>(&masked).is_ok(), "still JSON");
        assert_eq!(
            m.scrub("key sk-abcdefghijklmnopqrstuvwx end"),
            "key ******** end"
        );
        assert_eq!(m.scrub("mail me@example.com"), "mail me@example.com");
        let k = Masker::new();
        k.add_secret("my-key-value");
        assert_eq!(k.scrub("x my-key-value y"), "x ******** y");
    }

    #[test]
    fn events_are_masked_and_keep_their_screenshots() {
        use crate::domain::{Action, ElementId, Observation, Screenshot};
        let m = Masker::new();
        let obs = Observation {
            url: "http://u:pw@127.0.0.1/signin".into(),
            screenshot: Some(Screenshot { png: vec![1, 2, 3] }),
            ..Observation::default()
        };
        let PlanEvent::Observed { observation, .. } = m.mask_event(&PlanEvent::Observed {
            step: 1,
            observation: Box::new(obs),
        }) else {
            panic!("an observation stays an observation");
        };
        assert_eq!(observation.url, "http://********@127.0.0.1/signin");
        assert_eq!(observation.screenshot.map(|s| s.png), Some(vec![1, 2, 3]));
        m.add_secret("typed-secret");
        let event = PlanEvent::Executed {
            action: Action::Type {
                id: ElementId(9),
                text: "typed-secret".into(),
                enter: true,
            },
            error: None,
        };
        let PlanEvent::Executed { action, .. } = m.mask_event(&event) else {
            panic!("the kind is kept");
        };
        assert_eq!(action.to_string(), "type [9] [********] [1]");
        // A masked key press still reads as an action (sessions reopen).
        m.observe(
            2,
            &mut json!({"elements": [{"id": 3, "input_type": "password", "focused": true}]}),
        );
        let PlanEvent::Executed { action, .. } = m.mask_event(&PlanEvent::Executed {
            action: Action::Press { keys: "q".into() },
            error: None,
        }) else {
            panic!("the kind is kept");
        };
        assert_eq!(action.to_string(), "press [********]");
    }
}
