//! What really changed between two observations, and which parts of a
//! world model's prediction the real page does not bear out.

use std::collections::{HashMap, VecDeque};

use serde::{Deserialize, Serialize};

use super::observation::{Element, Observation};

/// Element ids differ between observations, so elements are matched by what a
/// person would recognise them by: role and name (repeated ones pairwise).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObservationDiff {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub url: Option<(String, String)>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub title: Option<(String, String)>,
    /// Element lines (without ids) that appeared.
    pub added: Vec<String>,
    pub removed: Vec<String>,
    /// (before, after) lines of elements whose value, checked state or
    /// options changed.
    pub changed: Vec<(String, String)>,
}

impl ObservationDiff {
    pub fn is_empty(&self) -> bool {
        self.url.is_none()
            && self.title.is_none()
            && self.added.is_empty()
            && self.removed.is_empty()
            && self.changed.is_empty()
    }
}

fn key(e: &Element) -> (String, String) {
    (e.role.clone(), e.name.clone())
}

/// An element's line without its id: ids are per observation.
fn line(e: &Element) -> String {
    let text = e.to_string();
    match text.split_once("] ") {
        Some((_, rest)) => rest.to_string(),
        None => text,
    }
}

/// The elements behind an [`ObservationDiff`], for callers that word the
/// change themselves.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ElementChanges<'a> {
    pub added: Vec<&'a Element>,
    pub removed: Vec<&'a Element>,
    /// (before, after) pairs whose value, checked state or options changed.
    pub changed: Vec<(&'a Element, &'a Element)>,
}

pub fn element_changes<'a>(before: &'a Observation, after: &'a Observation) -> ElementChanges<'a> {
    // Indices of the earlier elements by key, in page order.
    let mut pool: HashMap<(String, String), VecDeque<usize>> = HashMap::new();
    for (i, e) in before.elements.iter().enumerate() {
        pool.entry(key(e)).or_default().push_back(i);
    }
    let mut matched = vec![false; before.elements.len()];
    let mut c = ElementChanges::default();
    for e in &after.elements {
        match pool.get_mut(&key(e)).and_then(VecDeque::pop_front) {
            Some(i) => {
                matched[i] = true;
                let old = &before.elements[i];
                if old.value != e.value || old.checked != e.checked || old.options != e.options {
                    c.changed.push((old, e));
                }
            }
            None => c.added.push(e),
        }
    }
    c.removed = before
        .elements
        .iter()
        .zip(&matched)
        .filter(|(_, m)| !**m)
        .map(|(e, _)| e)
        .collect();
    c
}

pub fn diff(before: &Observation, after: &Observation) -> ObservationDiff {
    let c = element_changes(before, after);
    let mut d = ObservationDiff {
        added: c.added.iter().map(|e| line(e)).collect(),
        removed: c.removed.iter().map(|e| line(e)).collect(),
        changed: c.changed.iter().map(|(a, b)| (line(a), line(b))).collect(),
        ..ObservationDiff::default()
    };
    if before.url != after.url {
        d.url = Some((before.url.clone(), after.url.clone()));
    }
    if before.title != after.title {
        d.title = Some((before.title.clone(), after.title.clone()));
    }
    d
}

/// Quoted phrases of a prediction ("a \"Checkout\" button appears") that the
/// real page after the action does not contain anywhere: likely
/// hallucinations of the world model.
pub fn unsupported_claims(prediction: &str, after: &Observation) -> Vec<String> {
    let page = format!(
        "{}\n{}\n{}",
        after.url,
        after.title,
        after
            .elements
            .iter()
            .map(|e| format!("{} {}", e.name, e.value.as_deref().unwrap_or("")))
            .collect::<Vec<_>>()
            .join("\n")
    )
    .to_lowercase();
    quoted_phrases(prediction)
        .into_iter()
        .filter(|p| !page.contains(&p.to_lowercase()))
        .collect()
}

/// The short quoted phrases of a text, in every quoting style it uses.
pub fn quoted_phrases(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (open, close) in [('"', '"'), ('\u{201c}', '\u{201d}'), ('\'', '\'')] {
        let mut rest = text;
        while let Some(start) = rest.find(open) {
            let after = &rest[start + open.len_utf8()..];
            let Some(end) = after.find(close) else { break };
            let phrase = after[..end].trim();
            // Apostrophes ("don't") are not quotes: ask for a short phrase
            // that starts with a letter or digit.
            if !phrase.is_empty()
                && phrase.len() <= 80
                && phrase.chars().next().is_some_and(char::is_alphanumeric)
            {
                out.push(phrase.to_string());
            }
            rest = &after[end + close.len_utf8()..];
        }
    }
    out.sort();
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::ElementId;

    fn el(id: u32, role: &str, name: &str) -> Element {
        Element::control(id, role, name)
    }

    fn obs(url: &str, elements: Vec<Element>) -> Observation {
        Observation {
            url: url.into(),
            title: url.into(),
            elements,
            ..Observation::default()
        }
    }

    #[test]
    fn added_removed_and_changed_elements_ignore_ids() {
        let mut field = el(2, "textbox", "Search");
        let before = obs(
            "a",
            vec![
                el(0, "link", "Home"),
                el(1, "button", "Open menu"),
                field.clone(),
            ],
        );
        field.id = Some(ElementId(0));
        field.value = Some("shoes".into());
        let after = obs(
            "a",
            vec![field, el(1, "link", "Home"), el(2, "link", "Shoes")],
        );
        let d = diff(&before, &after);
        assert_eq!(d.added, vec!["[link] [Shoes]"]);
        assert_eq!(d.removed, vec!["[button] [Open menu]"]);
        assert_eq!(
            d.changed,
            vec![(
                "[textbox] [Search]".to_string(),
                "[textbox] [Search] value: \"shoes\"".to_string()
            )]
        );
        assert!(d.url.is_none());
    }

    #[test]
    fn repeated_elements_are_matched_pairwise() {
        let before = obs("a", vec![el(0, "link", "More"), el(1, "link", "More")]);
        let after = obs("b", vec![el(0, "link", "More")]);
        let d = diff(&before, &after);
        assert_eq!(d.removed, vec!["[link] [More]"]);
        assert_eq!(d.url, Some(("a".into(), "b".into())));
        assert!(diff(&before, &before).is_empty());
    }

    #[test]
    fn quoted_claims_missing_from_the_page_are_flagged() {
        let after = obs(
            "http://x/cart",
            vec![el(0, "button", "Checkout"), el(1, "heading", "Your cart")],
        );
        let prediction = "State changes: the page shows \"Your cart\" with a \"Checkout\" button and a \"Gift card\" field; it won't reload.";
        assert_eq!(unsupported_claims(prediction, &after), vec!["Gift card"]);
    }
}
