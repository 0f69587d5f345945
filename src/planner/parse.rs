//! Reading the refiner's, world model's and reward model's answers, leniently
//! (models vary the format) but never by guessing a verdict.

use super::roles::ImaginedAction;
use crate::domain::{Action, LEAD_IN, ScoreSample, Verdict, parse_model_output};

/// The kept indices from `Selected actions: 0;2;3` (the last such line);
/// `None` when there is no such line or it names no valid index.
pub fn refinement(answer: &str, count: usize) -> Option<Vec<usize>> {
    let line = answer
        .lines()
        .rev()
        .find_map(|l| after_label(l, "selected actions"))?;
    let mut keep: Vec<usize> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|t| t.parse().ok())
        .filter(|&i| i < count)
        .collect();
    keep.sort_unstable();
    keep.dedup();
    (!keep.is_empty()).then_some(keep)
}

/// The imagined policy's next action: an imagined `stop` in the grammar, or
/// the sentence naming the operation and the element, taken from the code
/// span after the lead-in phrase (or the line after it); `None` when the
/// answer has neither, so the trajectory shows an unreadable step.
pub fn imagined_action(answer: &str) -> Option<ImaginedAction> {
    if let Ok(stop @ Action::Stop { .. }) = parse_model_output(answer) {
        return Some(ImaginedAction::Real(stop));
    }
    // ASCII lowercasing keeps byte offsets, so a match maps back into `answer`.
    let lower = answer.to_ascii_lowercase();
    let at = lower.rfind(&LEAD_IN.to_ascii_lowercase())?;
    let region = &answer[at + LEAD_IN.len()..];
    let words = code_span(region).unwrap_or_else(|| region.lines().next().unwrap_or(""));
    let words = words
        .trim()
        .trim_start_matches([':', ' '])
        .trim_end_matches(['.', ' '])
        .trim_matches(['"', '\'', '`'])
        .trim();
    (!words.is_empty()).then(|| ImaginedAction::Said(words.to_string()))
}

/// The first non-empty line of the first code span (``` or `) in `text`.
fn code_span(text: &str) -> Option<&str> {
    let (fence, start) = match text.find("```") {
        Some(at) => ("```", at + 3),
        None => ("`", text.find('`')? + 1),
    };
    let rest = &text[start..];
    let inner = &rest[..rest.find(fence)?];
    inner.lines().map(str::trim).find(|l| !l.is_empty())
}

/// What follows `label:` on a line (case-insensitive, markdown emphasis allowed).
fn after_label<'a>(line: &'a str, label: &str) -> Option<&'a str> {
    let trimmed = line.trim().trim_start_matches(['*', '#', '-', ' ']);
    let lower = trimmed.to_ascii_lowercase();
    if !lower.starts_with(label) {
        return None;
    }
    let rest = &trimmed[label.len()..];
    let rest = rest.trim_start_matches(['*', ' ']);
    rest.strip_prefix(':')
        .map(|r| r.trim().trim_start_matches(['*', ' ']))
}

/// The predicted change: what follows `State changes:` when the model used
/// the label, otherwise the whole answer (Dreamer-7B writes free text).
pub fn state_change(answer: &str) -> String {
    let lower = answer.to_ascii_lowercase();
    match lower.find("state changes:") {
        Some(at) => answer[at + "state changes:".len()..].trim().to_string(),
        None => answer.trim().to_string(),
    }
}

/// `Thoughts: ...` / `Status: "success"` / `On the right track to success: "yes"`.
pub fn score(answer: &str) -> ScoreSample {
    let mut verdict = None;
    let mut on_track = None;
    let mut thoughts = Vec::new();
    let mut in_thoughts = false;
    for line in answer.lines() {
        if let Some(v) = after_label(line, "status") {
            verdict = match unquote(v).as_str() {
                "success" => Some(Verdict::Success),
                "failure" | "fail" | "failed" => Some(Verdict::Failure),
                _ => verdict,
            };
            in_thoughts = false;
        } else if let Some(v) = after_label(line, "on the right track to success")
            .or_else(|| after_label(line, "on the right track"))
        {
            on_track = match unquote(v).as_str() {
                "yes" | "true" => Some(true),
                "no" | "false" => Some(false),
                _ => on_track,
            };
            in_thoughts = false;
        } else if let Some(v) = after_label(line, "thoughts") {
            thoughts.push(v.to_string());
            in_thoughts = true;
        } else if in_thoughts {
            thoughts.push(line.trim().to_string());
        }
    }
    let reasoning = if thoughts.is_empty() {
        answer.trim().to_string()
    } else {
        thoughts.join(" ").trim().to_string()
    };
    ScoreSample {
        verdict,
        on_track,
        reasoning,
        counts_zero: false,
    }
}

fn unquote(v: &str) -> String {
    v.trim()
        .trim_matches(|c: char| c == '"' || c == '\'' || c == '`' || c == '*' || c == '.')
        .trim()
        .to_ascii_lowercase()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refinement_reads_the_last_selected_line() {
        let a = "0: relevant\n1: irrelevant\nSelected actions: 0;2;7\n";
        assert_eq!(refinement(a, 3), Some(vec![0, 2]), "7 is out of range");
        assert_eq!(
            refinement("**Selected actions:** 1, 0", 2),
            Some(vec![0, 1])
        );
        assert_eq!(refinement("I would keep all of them.", 3), None);
        assert_eq!(refinement("Selected actions: none", 3), None);
    }

    #[test]
    fn an_imagined_action_is_read_as_words_or_as_a_stop() {
        let said = |s: &str| Some(ImaginedAction::Said(s.to_string()));
        assert_eq!(
            imagined_action(
                "The cart now holds the hat. In summary, the next action I will perform is ```click the 'Checkout' link```"
            ),
            said("click the 'Checkout' link")
        );
        assert_eq!(
            imagined_action(
                "In summary, the next action I will perform is `type \"red hat\" into the search box`."
            ),
            said("type \"red hat\" into the search box")
        );
        assert_eq!(
            imagined_action(
                "In summary, the next action I will perform is: hover over the Menu button."
            ),
            said("hover over the Menu button")
        );
        assert_eq!(
            imagined_action(
                "Done. In summary, the next action I will perform is ```stop [$18.99]```"
            ),
            Some(ImaginedAction::Real(Action::Stop {
                answer: "$18.99".into()
            }))
        );
        assert_eq!(imagined_action("I am not sure what to do."), None);
        assert_eq!(
            imagined_action("In summary, the next action I will perform is ``````"),
            None
        );
    }

    #[test]
    fn state_change_with_and_without_the_label() {
        assert_eq!(
            state_change("Reasoning.\nState changes: A menu opens."),
            "A menu opens."
        );
        assert_eq!(
            state_change("  The cart now shows one item. "),
            "The cart now shows one item."
        );
    }

    #[test]
    fn scores_are_read_from_the_three_lines() {
        let s = score(
            "Thoughts: the cart\nhas the hat.\nStatus: \"success\"\nOn the right track to success: \"yes\"",
        );
        assert_eq!(s.verdict, Some(Verdict::Success));
        assert_eq!(s.on_track, Some(true));
        assert_eq!(s.reasoning, "the cart has the hat.");
        assert_eq!(s.value(), Some(1.0));
        let s = score("**Status:** failure\n**On the right track to success:** yes");
        assert_eq!(s.value(), Some(0.5));
        let s = score("Status: maybe");
        assert_eq!(s.value(), None, "an unreadable verdict is not guessed");
        assert_eq!(score("I think it works").value(), None);
    }
}
