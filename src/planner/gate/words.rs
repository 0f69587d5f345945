//! The words that mark a control, or the address a form posts to, as
//! committing something that cannot be undone.

/// Words that mark a control as committing something that cannot be undone.
pub(super) const IRREVERSIBLE: [&str; 17] = [
    "place order",
    "buy",
    "pay",
    "purchase",
    "checkout now",
    "confirm",
    "submit",
    "delete",
    "remove",
    "send",
    "post",
    "publish",
    "transfer",
    "book now",
    "subscribe",
    "unsubscribe",
    "order now",
];

/// What a POST form's button publishes under a name of its own.
pub(super) const PUBLISHING: [&str; 3] = ["comment", "reply", "review"];

pub(super) fn has_word(text: &str, phrase: &str) -> bool {
    let text = text.to_lowercase();
    let words: Vec<&str> = text
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .collect();
    let wanted: Vec<&str> = phrase.split(' ').collect();
    words.windows(wanted.len()).any(|w| w == wanted.as_slice())
}

/// Words in the address a POST form sends to that name an irreversible
/// effect, whatever its button says ("Go" to `/account/delete`).
const IRREVERSIBLE_PATHS: [&str; 20] = [
    "delete",
    "remove",
    "destroy",
    "checkout",
    "order",
    "orders",
    "pay",
    "payment",
    "purchase",
    "transfer",
    "send",
    "contact",
    "message",
    "comment",
    "reply",
    "review",
    "publish",
    "submit",
    "subscribe",
    "unsubscribe",
];

/// The first word of `IRREVERSIBLE` (or, for a POST form, of `PUBLISHING`)
/// that a control's label holds.
pub(super) fn risky_word(label: &str, post: bool) -> Option<&'static str> {
    IRREVERSIBLE
        .iter()
        .chain(PUBLISHING.iter().filter(|_| post))
        .find(|w| has_word(label, w))
        .copied()
}

/// The path segments of a URL, as words.
pub(super) fn path_word(url: &str) -> Option<&'static str> {
    let path = url::Url::parse(url).ok()?.path().to_lowercase();
    let segments: Vec<&str> = path
        .split(|c: char| !c.is_alphanumeric())
        .filter(|s| !s.is_empty())
        .collect();
    IRREVERSIBLE_PATHS
        .iter()
        .find(|w| segments.contains(w))
        .copied()
}
