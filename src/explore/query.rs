//! What a walk types: a query from the policy model, or offline a few of
//! the page's own words (a search for words the site uses finds something).

use std::sync::Arc;

use async_trait::async_trait;

use super::describe::spent;
use crate::domain::{Element, Observation};
use crate::llm::{ChatModel, ChatRequest, ImageDetail, LlmError, Message, Part, Png};
use crate::planner::prompts::Prompts;
use crate::planner::report::LlmTotals;

/// The longest text a walk types; longer model answers are cut at a word.
pub const MAX_QUERY_CHARS: usize = 80;

#[async_trait]
pub trait QueryWriter: Send + Sync {
    /// Text to type into `field` of `page`; `seed` makes offline choices
    /// repeatable.
    async fn query(
        &self,
        page: &Observation,
        field: &Element,
        seed: u64,
    ) -> Result<(String, LlmTotals), LlmError>;
}

/// Words of the page: 1 to 3 consecutive words of one link or text line.
pub struct PageWords;

const STOP_WORDS: [&str; 24] = [
    "the", "and", "for", "with", "your", "you", "our", "all", "this", "that", "from", "are", "was",
    "has", "have", "not", "but", "more", "new", "sign", "cart", "home", "menu", "page",
];

fn words_of(text: &str) -> Vec<String> {
    text.split(|c: char| !c.is_alphanumeric() && c != '-' && c != '\'')
        .map(|w| w.trim_matches(|c: char| c == '-' || c == '\''))
        .filter(|w| w.chars().count() >= 3 && w.chars().any(char::is_alphabetic))
        .map(str::to_string)
        .collect()
}

/// The offline query: deterministic in `seed`, never empty.
pub fn page_words(page: &Observation, seed: u64) -> String {
    let mut rng = fastrand::Rng::with_seed(seed);
    let lines: Vec<Vec<String>> = page
        .elements
        .iter()
        .filter(|e| e.role == "link" || e.role == "StaticText" || e.role == "heading")
        .map(|e| {
            words_of(&e.name)
                .into_iter()
                .filter(|w| !STOP_WORDS.contains(&w.to_lowercase().as_str()))
                .collect::<Vec<_>>()
        })
        .filter(|w| !w.is_empty() && w.len() <= 12)
        .collect();
    let Some(words) = lines.get(rng.usize(..lines.len().max(1))) else {
        return "help".into();
    };
    let take = rng.usize(1..=words.len().min(3));
    let start = rng.usize(..=words.len() - take);
    words[start..start + take].join(" ").to_lowercase()
}

#[async_trait]
impl QueryWriter for PageWords {
    async fn query(
        &self,
        page: &Observation,
        _field: &Element,
        seed: u64,
    ) -> Result<(String, LlmTotals), LlmError> {
        Ok((page_words(page, seed), LlmTotals::default()))
    }
}

/// The policy model asked with the `explore_query` template.
pub struct ModelQueries {
    pub model: Arc<dyn ChatModel>,
    pub prompts: Arc<Prompts>,
    pub detail: ImageDetail,
    pub temperature: f32,
    /// False for a text-only model (`vision = false`): no screenshot.
    pub images: bool,
}

/// The text of an answer: its first double-quoted part, else its first
/// non-empty line; cut to [`MAX_QUERY_CHARS`] at a word.
pub fn read_query(raw: &str) -> Option<String> {
    let quoted = raw
        .split_once('"')
        .and_then(|(_, rest)| rest.split_once('"'));
    let text = match quoted {
        Some((inside, _)) if !inside.trim().is_empty() => inside.trim().to_string(),
        _ => raw
            .lines()
            .map(|l| l.trim().trim_matches(['`', '\'', '*', '"']).trim())
            .find(|l| !l.is_empty())?
            .to_string(),
    };
    let mut out = String::new();
    for word in text.split_whitespace() {
        if out.chars().count() + word.chars().count() + 1 > MAX_QUERY_CHARS {
            break;
        }
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(word);
    }
    (!out.is_empty()).then_some(out)
}

#[async_trait]
impl QueryWriter for ModelQueries {
    async fn query(
        &self,
        page: &Observation,
        field: &Element,
        seed: u64,
    ) -> Result<(String, LlmTotals), LlmError> {
        let mut parts = Vec::new();
        if let Some(shot) = page.screenshot.as_ref().filter(|_| self.images) {
            parts.push(Part::Image {
                png: Png(Arc::new(shot.png.clone())),
                detail: self.detail,
            });
        }
        let target = super::describe::referring_expression(field, page);
        parts.push(Part::Text(self.prompts.explore_query(
            &page.url,
            &page.title,
            &target,
        )));
        let mut request = ChatRequest::new("policy", vec![Message::user(parts)]);
        request.temperature = Some(self.temperature);
        request.max_tokens = Some(64);
        let response = self.model.complete(&request).await?;
        let cost = spent(&request, &response);
        let raw = response.choices.first().cloned().unwrap_or_default();
        // An answer with no usable text still lets the walk go on.
        let text = read_query(&raw).unwrap_or_else(|| page_words(page, seed));
        Ok((text, cost))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn text(role: &str, name: &str) -> Element {
        Element {
            role: role.into(),
            name: name.into(),
            ..Element::default()
        }
    }

    #[test]
    fn offline_queries_are_words_of_the_page() {
        let page = Observation {
            elements: vec![
                text("link", "Voltra Portable Charger"),
                text("StaticText", "Free shipping over $50"),
                text("button", "Buy"),
            ],
            ..Observation::default()
        };
        let vocabulary = "voltra portable charger free shipping over";
        for seed in 0..50 {
            let q = page_words(&page, seed);
            assert!(!q.is_empty());
            for w in q.split(' ') {
                assert!(vocabulary.contains(w), "{q:?}");
            }
            assert_eq!(q, page_words(&page, seed), "repeatable");
        }
        assert_eq!(page_words(&Observation::default(), 1), "help");
    }

    #[test]
    fn model_answers_are_read_as_one_short_text() {
        assert_eq!(
            read_query("\"hiking boots\"").as_deref(),
            Some("hiking boots")
        );
        assert_eq!(
            read_query("Sure! I would type \"usb c cable\" here.").as_deref(),
            Some("usb c cable")
        );
        assert_eq!(
            read_query("\n  `red tent`\nmore").as_deref(),
            Some("red tent")
        );
        assert_eq!(read_query("  \n \"\" "), None);
        let long = format!("\"{}\"", "word ".repeat(40));
        assert!(read_query(&long).unwrap().chars().count() <= MAX_QUERY_CHARS);
    }

    proptest! {
        #[test]
        fn read_query_is_bounded_and_never_panics(raw in "\\PC{0,300}") {
            if let Some(q) = read_query(&raw) {
                prop_assert!(!q.is_empty());
                prop_assert!(q.chars().count() <= MAX_QUERY_CHARS);
            }
        }
    }
}
