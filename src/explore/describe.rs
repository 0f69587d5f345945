//! Describing a transition (WebDreamer appendix C): a referring expression
//! for the element acted on and a functional description of what changed.
//! A vision model (the `[describer]` role) looks at the screenshots before
//! and after; offline, both come from the observed difference.

use async_trait::async_trait;
use serde::{Deserialize, Serialize};

use crate::domain::diff::{ObservationDiff, element_changes};
use crate::domain::{Action, Element, Observation};
use crate::llm::{ChatModel, ChatRequest, ImageDetail, LlmError, Message, Part, Png};
use crate::planner::prompts::Prompts;
use crate::planner::report::LlmTotals;

/// One interaction as it really happened.
pub struct Transition<'a> {
    pub before: &'a Observation,
    pub after: &'a Observation,
    pub action: &'a Action,
    pub element: &'a Element,
    pub diff: &'a ObservationDiff,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Description {
    /// How a person would point at the element: `the "Add to Cart" button`.
    pub element: String,
    /// What changed and what it means for a user.
    pub change: String,
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum DescribeError {
    #[error(transparent)]
    Model(#[from] LlmError),
    #[error("the describer's answer has no {missing} line (`{missing}: ...`): {raw:?}")]
    Unreadable { missing: &'static str, raw: String },
}

#[async_trait]
pub trait Describer: Send + Sync {
    /// `model` for a vision model, `observed` for the offline description.
    fn source(&self) -> &'static str;

    /// Whether it looks at the screenshots: a change only they show (a
    /// highlight, a tooltip drawn by CSS) is worth describing only then.
    fn sees_pixels(&self) -> bool;

    /// The description, and what the model calls cost.
    async fn describe(&self, t: &Transition<'_>)
    -> Result<(Description, LlmTotals), DescribeError>;
}

/// `the link "Laptops"`, or for an unnamed element where it is.
pub fn referring_expression(e: &Element, page: &Observation) -> String {
    let name = e.name.split_whitespace().collect::<Vec<_>>().join(" ");
    let role = if e.role.is_empty() {
        "element"
    } else {
        &e.role
    };
    if !name.is_empty() {
        return format!("the {role} \"{name}\"");
    }
    let (x, y) = e.bbox.center();
    let (w, h) = (
        page.scroll.viewport_width.max(1.0),
        page.scroll.viewport_height.max(1.0),
    );
    let vertical = if y < h / 3.0 {
        "top"
    } else if y > 2.0 * h / 3.0 {
        "bottom"
    } else {
        "middle"
    };
    let horizontal = if x < w / 3.0 {
        "left"
    } else if x > 2.0 * w / 3.0 {
        "right"
    } else {
        "centre"
    };
    format!("the unnamed {role} at the {vertical} {horizontal} of the page")
}

/// The description derived from the element list's difference: no model.
pub struct ObservedDescriber;

#[async_trait]
impl Describer for ObservedDescriber {
    fn source(&self) -> &'static str {
        "observed"
    }

    fn sees_pixels(&self) -> bool {
        false
    }

    async fn describe(
        &self,
        t: &Transition<'_>,
    ) -> Result<(Description, LlmTotals), DescribeError> {
        Ok((
            Description {
                element: referring_expression(t.element, t.before),
                change: observed_change(t.before, t.after),
            },
            LlmTotals::default(),
        ))
    }
}

/// How a person would mention an element in a sentence.
fn mention(e: &Element) -> String {
    let name: String = e.name.split_whitespace().collect::<Vec<_>>().join(" ");
    let name = if name.chars().count() > 60 {
        format!("{}...", name.chars().take(57).collect::<String>())
    } else {
        name
    };
    match e.role.as_str() {
        _ if name.is_empty() => format!("an unnamed {}", e.role),
        "StaticText" => format!("the text \"{name}\""),
        "img" | "image" => format!("an image of \"{name}\""),
        role => format!("the {role} \"{name}\""),
    }
}

/// `a, b and c`, with `and N more` past `max`.
fn list(items: &[String], max: usize) -> String {
    let shown: Vec<&String> = items.iter().take(max).collect();
    let more = items.len().saturating_sub(max);
    let mut out = match shown.as_slice() {
        [] => String::new(),
        [one] => one.to_string(),
        [init @ .., last] => format!(
            "{} and {last}",
            init.iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    if more > 0 {
        out = format!("{out}, and {more} more");
    }
    out
}

/// What a state change of one element means in words.
fn changed(before: &Element, after: &Element) -> String {
    let who = mention(after);
    if before.checked != after.checked {
        return match after.checked {
            Some(true) => format!("{who} is now checked"),
            _ => format!("{who} is now unchecked"),
        };
    }
    if before.value != after.value {
        let value = after.value.as_deref().unwrap_or("");
        return if value.is_empty() {
            format!("{who} is now empty")
        } else if after.options.is_empty() {
            format!("{who} now holds \"{value}\"")
        } else {
            format!("{who} now shows \"{value}\"")
        };
    }
    format!("{who} now offers {} options", after.options.len())
}

/// A functional description from the element lists alone (no model):
/// where the page went, what appeared, changed and went away.
pub fn observed_change(before: &Observation, after: &Observation) -> String {
    let c = element_changes(before, after);
    let mut parts = Vec::new();
    if before.url != after.url {
        let path = url::Url::parse(&after.url)
            .map(|u| match u.query() {
                Some(q) => format!("{}?{q}", u.path()),
                None => u.path().to_string(),
            })
            .unwrap_or_else(|_| after.url.clone());
        let title = after.title.trim();
        parts.push(if title.is_empty() {
            format!("A new page opens at {path}.")
        } else {
            format!("A new page opens: \"{title}\" ({path}).")
        });
        // What the new page is about: its headings and first content.
        let mut shown: Vec<&Element> = c
            .added
            .iter()
            .copied()
            .filter(|e| e.role == "heading")
            .collect();
        shown.extend(c.added.iter().copied().filter(|e| e.role != "heading"));
        let items: Vec<String> = shown.iter().map(|e| mention(e)).collect();
        if !items.is_empty() {
            parts.push(format!("It shows {}.", list(&items, 8)));
        }
    } else {
        if before.title != after.title {
            parts.push(format!(
                "The page's title becomes \"{}\".",
                after.title.trim()
            ));
        }
        let changes: Vec<String> = c.changed.iter().map(|(b, a)| changed(b, a)).collect();
        if !changes.is_empty() {
            let mut sentence = list(&changes, 5);
            if let Some(first) = sentence.get(..1) {
                sentence = format!("{}{}", first.to_uppercase(), &sentence[1..]);
            }
            parts.push(format!("{sentence}."));
        }
        let added: Vec<String> = c.added.iter().map(|e| mention(e)).collect();
        if !added.is_empty() {
            parts.push(format!("Newly shown: {}.", list(&added, 8)));
        }
        let removed: Vec<String> = c.removed.iter().map(|e| mention(e)).collect();
        if !removed.is_empty() {
            parts.push(format!("No longer shown: {}.", list(&removed, 5)));
        }
    }
    if parts.is_empty() {
        "Nothing on the page changes but its look (a highlight or a focus ring).".into()
    } else {
        parts.join(" ")
    }
}

/// A vision model asked with the `describer_*` templates.
pub struct ModelDescriber {
    pub model: std::sync::Arc<dyn ChatModel>,
    pub prompts: std::sync::Arc<Prompts>,
    pub detail: ImageDetail,
    pub temperature: f32,
    pub max_tokens: u32,
    /// False for a text-only model (`vision = false`): the screenshots stay
    /// out and it describes from the element lists.
    pub images: bool,
}

impl ModelDescriber {
    /// The screenshot before with a red box around the element acted on;
    /// the plain screenshot when it cannot be marked (the element is out of
    /// the picture, or the image is not a PNG the marker reads).
    pub fn boxed_before(&self, t: &Transition<'_>) -> Option<Png> {
        let shot = t.before.screenshot.as_ref().filter(|_| self.images)?;
        let png = super::mark::marked_screenshot(&shot.png, t.before, &t.element.bbox)
            .unwrap_or_else(|| {
                tracing::debug!(
                    "explore: {} could not be boxed on the screenshot; it goes plain",
                    t.element
                );
                shot.png.clone()
            });
        Some(Png(std::sync::Arc::new(png)))
    }

    /// Both requests begin alike (the boxed page before), so a provider's
    /// prompt cache serves the second.
    fn opening(&self, boxed: Option<&Png>, what: &str) -> Vec<Part> {
        let mut parts = Vec::new();
        if !self.images {
            parts.push(Part::Text(format!(
                "The screenshots are left out (this model reads text only): {what}"
            )));
        }
        parts.push(Part::Text(
            "The page before the interaction (the red rectangle marks the element acted on):"
                .into(),
        ));
        parts.extend(boxed.map(|png| Part::Image {
            png: png.clone(),
            detail: self.detail,
        }));
        parts
    }

    /// The request that names the element: the boxed page before, then the
    /// `describer_element` template.
    pub fn element_messages(&self, t: &Transition<'_>, boxed: Option<&Png>) -> Vec<Message> {
        let mut parts = self.opening(boxed, "name the element from its line in the element list.");
        parts.push(Part::Text(self.prompts.describer_element(
            &t.action.to_string(),
            &t.element.to_string(),
            &t.before.url,
        )));
        vec![Message::user(parts)]
    }

    /// The request that describes the change: the boxed page before, the
    /// page after, then the `describer_change` template.
    pub fn change_messages(&self, t: &Transition<'_>, boxed: Option<&Png>) -> Vec<Message> {
        let difference = if t.diff.is_empty() {
            "Nothing in the element list changed.".to_string()
        } else {
            observed_change(t.before, t.after)
        };
        let mut parts = self.opening(boxed, "describe from what changed in the element list.");
        parts.push(Part::Text("The page after the interaction:".into()));
        parts.extend(
            t.after
                .screenshot
                .as_ref()
                .filter(|_| self.images)
                .map(|s| Part::Image {
                    png: Png(std::sync::Arc::new(s.png.clone())),
                    detail: self.detail,
                }),
        );
        parts.push(Part::Text(self.prompts.describer_change(
            &t.action.to_string(),
            &t.element.to_string(),
            &t.before.url,
            &t.after.url,
            &difference,
        )));
        vec![Message::user(parts)]
    }

    async fn ask(&self, messages: Vec<Message>) -> Result<(String, LlmTotals), DescribeError> {
        let mut request = ChatRequest::new("describer", messages);
        request.temperature = Some(self.temperature);
        request.max_tokens = Some(self.max_tokens);
        let response = self.model.complete(&request).await?;
        let spent = spent(&request, &response);
        Ok((
            response.choices.into_iter().next().unwrap_or_default(),
            spent,
        ))
    }
}

#[async_trait]
impl Describer for ModelDescriber {
    fn source(&self) -> &'static str {
        "model"
    }

    fn sees_pixels(&self) -> bool {
        true
    }

    /// Two requests, one per question, sent together: each question gets
    /// its own instructions and its own answer (as the paper's pipeline
    /// asks them), so neither answer is shaped by the other's format.
    async fn describe(
        &self,
        t: &Transition<'_>,
    ) -> Result<(Description, LlmTotals), DescribeError> {
        let boxed = self.boxed_before(t);
        let (element, change) = futures::future::join(
            self.ask(self.element_messages(t, boxed.as_ref())),
            self.ask(self.change_messages(t, boxed.as_ref())),
        )
        .await;
        let ((element_raw, mut spent), (change_raw, change_spent)) = (element?, change?);
        spent.add(&change_spent);
        Ok((
            Description {
                element: parse_labelled(&element_raw, "element")?,
                change: parse_labelled(&change_raw, "change")?,
            },
            spent,
        ))
    }
}

/// What one call cost, in the run summary's terms.
pub fn spent(request: &ChatRequest, response: &crate::llm::ChatResponse) -> LlmTotals {
    LlmTotals {
        requests: u64::from(response.requests),
        input_tokens: response.usage.input_tokens,
        output_tokens: response.usage.output_tokens,
        images: request.image_count() as u64,
        cost_usd: response.cost_usd.unwrap_or(0.0),
        unpriced_calls: u64::from(response.cost_usd.is_none()),
    }
}

/// The label a line starts with (`Element:`, `**Change:**`, `- element -`),
/// and the rest of the line.
fn labelled(line: &str) -> Option<(&'static str, &str)> {
    let bare = line.trim_start_matches(['-', '*', '#', ' ']);
    for label in ["element", "change"] {
        let Some(head) = bare.get(..label.len()) else {
            continue;
        };
        if !head.eq_ignore_ascii_case(label) {
            continue;
        }
        let rest = bare[label.len()..].trim_start_matches(['*', ' ']);
        // `Changes:` reads as `Change:` too.
        let rest = rest.strip_prefix(['s', 'S']).unwrap_or(rest);
        if let Some(rest) = rest.trim_start_matches(['*', ' ']).strip_prefix([':', '-']) {
            return Some((label, rest.trim_start_matches(['*', ' ']).trim_end()));
        }
    }
    None
}

/// The `Element: ...` and `Change: ...` parts of an answer, when present
/// and not empty (the change may run over several lines).
fn read_labels(raw: &str) -> (Option<String>, Option<String>) {
    let mut element: Option<String> = None;
    let mut change: Option<Vec<String>> = None;
    let mut in_change = false;
    for line in raw.lines() {
        if line.trim_start().starts_with("```") {
            continue;
        }
        match labelled(line) {
            Some(("element", rest)) if element.is_none() => {
                element = Some(rest.to_string());
                in_change = false;
            }
            Some(("change", rest)) if change.is_none() => {
                change = Some(vec![rest.to_string()]);
                in_change = true;
            }
            _ if in_change => {
                if let Some(lines) = change.as_mut() {
                    lines.push(line.trim().to_string());
                }
            }
            _ => {}
        }
    }
    // A whole answer in quotes loses them; quotes inside stay.
    let clean = |s: &str| {
        let s = s.trim();
        match s.strip_prefix('"').and_then(|s| s.strip_suffix('"')) {
            Some(inner) => inner.trim().to_string(),
            None => s.to_string(),
        }
    };
    let element = element.map(|e| clean(&e)).filter(|e| !e.is_empty());
    let change = change
        .map(|lines| clean(&lines.join(" ")))
        .filter(|c| !c.is_empty());
    (element, change)
}

fn unreadable(missing: &'static str, raw: &str) -> DescribeError {
    DescribeError::Unreadable {
        missing,
        raw: raw.to_string(),
    }
}

/// Reads the one part a request asks for (`label` is `element` or
/// `change`), code fences and Markdown bold allowed.
pub fn parse_labelled(raw: &str, label: &str) -> Result<String, DescribeError> {
    let (element, change) = read_labels(raw);
    if label == "element" {
        element.ok_or_else(|| unreadable("Element", raw))
    } else {
        change.ok_or_else(|| unreadable("Change", raw))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::{ElementId, Rect, Scroll};
    use proptest::prelude::*;

    /// Both parts from one answer, as the two readers see it.
    fn parse_description(raw: &str) -> Result<Description, DescribeError> {
        Ok(Description {
            element: parse_labelled(raw, "element")?,
            change: parse_labelled(raw, "change")?,
        })
    }

    #[test]
    fn answers_as_models_write_them_are_read() {
        let cases = [
            (
                "Element: the \"Laptops\" link in the menu\nChange: The Laptops category page opens.",
                "the \"Laptops\" link in the menu",
                "The Laptops category page opens.",
            ),
            (
                "```\n**Element:** the search box\n**Change:** Results for \"tent\" are listed.\nEach result shows a price.\n```",
                "the search box",
                "Results for \"tent\" are listed. Each result shows a price.",
            ),
            (
                "Sure.\n- element: the Colour select\n- changes: Blue is now chosen.",
                "the Colour select",
                "Blue is now chosen.",
            ),
            (
                "ELEMENT - \"Sign in\" button\nCHANGE - A sign-in form appears.",
                "\"Sign in\" button",
                "A sign-in form appears.",
            ),
        ];
        for (raw, element, change) in cases {
            let d = parse_description(raw).unwrap_or_else(|e| panic!("{raw:?}: {e}"));
            assert_eq!(d.element, element, "{raw:?}");
            assert_eq!(d.change, change, "{raw:?}");
        }
    }

    #[test]
    fn a_text_only_describer_gets_no_screenshots_and_is_told_so() {
        let model = crate::llm::OpenAiCompatible::new(crate::llm::OpenAiConfig::new(
            "http://127.0.0.1:9/v1",
            "m",
        ))
        .expect("a client");
        let shot = |b: u8| Observation {
            screenshot: Some(crate::domain::Screenshot { png: vec![b; 4] }),
            ..Observation::default()
        };
        let (before, after) = (shot(1), shot(2));
        let element = Element::default();
        let action = Action::Click { id: ElementId(1) };
        let diff = ObservationDiff::default();
        let t = Transition {
            before: &before,
            after: &after,
            action: &action,
            element: &element,
            diff: &diff,
        };
        let mut d = ModelDescriber {
            model: std::sync::Arc::new(model),
            prompts: std::sync::Arc::new(Prompts::default()),
            detail: ImageDetail::Auto,
            temperature: 0.0,
            max_tokens: 100,
            images: true,
        };
        let count = |m: &[Message]| {
            m[0].parts
                .iter()
                .filter(|p| matches!(p, Part::Image { .. }))
                .count()
        };
        let boxed = d.boxed_before(&t);
        assert_eq!(count(&d.element_messages(&t, boxed.as_ref())), 1);
        assert_eq!(count(&d.change_messages(&t, boxed.as_ref())), 2);
        d.images = false;
        let boxed = d.boxed_before(&t);
        assert_eq!(boxed, None);
        for m in [
            d.element_messages(&t, boxed.as_ref()),
            d.change_messages(&t, boxed.as_ref()),
        ] {
            assert_eq!(count(&m), 0);
            assert!(m[0].text().contains("reads text only"), "{}", m[0].text());
        }
    }

    #[test]
    fn answers_without_both_lines_are_errors_that_say_which() {
        let e = parse_labelled("Change: the menu opens", "element").unwrap_err();
        assert!(e.to_string().contains("no Element line"), "{e}");
        let e = parse_labelled("Element: the menu\nChange:   ", "change").unwrap_err();
        assert!(e.to_string().contains("no Change line"), "{e}");
        assert_eq!(
            parse_labelled("Change: the menu opens", "change").unwrap(),
            "the menu opens"
        );
        assert!(parse_description("").is_err());
    }

    proptest! {
        #[test]
        fn any_two_line_answer_reads_back(
            element in "[A-Za-z0-9][A-Za-z0-9 ,.'()]{0,40}",
            change in "[A-Za-z0-9][A-Za-z0-9 ,.;'()]{0,80}",
            bold in any::<bool>(),
        ) {
            let (l, r) = if bold { ("**", "**") } else { ("", "") };
            let raw = format!("{l}Element:{r} {element}\n{l}Change:{r} {change}\n");
            let d = parse_description(&raw).unwrap();
            prop_assert_eq!(d.element, element.trim());
            prop_assert_eq!(d.change, change.trim());
        }

        #[test]
        fn the_parser_never_panics(raw in "\\PC{0,200}") {
            let _ = parse_description(&raw);
        }
    }

    fn el(role: &str, name: &str) -> Element {
        Element {
            role: role.into(),
            name: name.into(),
            ..Element::default()
        }
    }

    #[test]
    fn observed_changes_read_as_sentences() {
        let home = Observation {
            url: "http://127.0.0.1:9/".into(),
            title: "Home".into(),
            elements: vec![el("link", "Laptops"), el("searchbox", "Search")],
            ..Observation::default()
        };
        let mut typed = home.clone();
        typed.elements[1].value = Some("tent".into());
        typed.elements.push(el("option", "tent stakes"));
        assert_eq!(
            observed_change(&home, &typed),
            "The searchbox \"Search\" now holds \"tent\". Newly shown: the option \"tent stakes\"."
        );
        let page = Observation {
            url: "http://127.0.0.1:9/c/laptops?page=2".into(),
            title: "Laptops".into(),
            elements: vec![
                el("link", "Laptops"),
                el("StaticText", "36 products"),
                el("heading", "Laptops"),
            ],
            ..Observation::default()
        };
        assert_eq!(
            observed_change(&home, &page),
            "A new page opens: \"Laptops\" (/c/laptops?page=2). It shows the heading \"Laptops\" and the text \"36 products\"."
        );
        let many: Vec<String> = (0..10).map(|i| i.to_string()).collect();
        assert_eq!(list(&many, 3), "0, 1 and 2, and 7 more");
        assert!(observed_change(&home, &home).contains("Nothing on the page changes"));
    }

    #[test]
    fn unnamed_elements_are_referred_to_by_place() {
        let page = Observation {
            scroll: Scroll {
                viewport_width: 1200.0,
                viewport_height: 900.0,
                ..Scroll::default()
            },
            ..Observation::default()
        };
        let icon = Element {
            id: Some(ElementId(3)),
            role: "button".into(),
            bbox: Rect {
                x: 1100.0,
                y: 10.0,
                width: 20.0,
                height: 20.0,
            },
            ..Element::default()
        };
        assert_eq!(
            referring_expression(&icon, &page),
            "the unnamed button at the top right of the page"
        );
        let named = Element {
            name: " Add to\n Cart ".into(),
            ..icon
        };
        assert_eq!(
            referring_expression(&named, &page),
            "the button \"Add to Cart\""
        );
    }
}
