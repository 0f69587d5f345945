//! The answer evaluators: a run's `stop` answer, normalised, against the
//! forms a task accepts or the phrases it must (and must not) contain.

use super::Verdict;

/// Lower case, white space collapsed, surrounding quotes and a final full stop dropped: what a
/// model adds around an answer without changing it.
pub fn normalise(text: &str) -> String {
    let words: Vec<&str> = text.split_whitespace().collect();
    let joined = words.join(" ").to_lowercase();
    let quote = |c: char| matches!(c, '"' | '\'' | '“' | '”' | '`');
    joined
        .trim_start_matches(|c: char| quote(c) || c == ' ')
        .trim_end_matches(|c: char| quote(c) || c == '.' || c == ' ')
        .to_string()
}

pub(super) fn answer_exact(any_of: &[String], answer: Option<&str>) -> Verdict {
    let Some(answer) = answer else {
        return Verdict::fail(format!(
            "expected the answer {}; the run gave no answer",
            quoted_list(any_of, "one of")
        ));
    };
    let got = normalise(answer);
    if any_of.iter().any(|a| normalise(a) == got) {
        Verdict::pass(format!(
            "the answer {answer:?} is {}",
            quoted_list(any_of, "one of")
        ))
    } else {
        Verdict::fail(format!(
            "expected the answer {}; found {answer:?}",
            quoted_list(any_of, "one of")
        ))
    }
}

pub(super) fn answer_contains(
    all_of: &[String],
    none_of: &[String],
    answer: Option<&str>,
) -> Verdict {
    if all_of.is_empty() {
        return Verdict::fail("the evaluator lists no phrase to look for".to_string());
    }
    let Some(answer) = answer else {
        return Verdict::fail(format!(
            "expected an answer containing {}; the run gave no answer",
            quoted_list(all_of, "all of")
        ));
    };
    let got = normalise(answer);
    let missing: Vec<String> = all_of
        .iter()
        .filter(|p| !contains_words(&got, &normalise(p)))
        .cloned()
        .collect();
    let forbidden: Vec<String> = none_of
        .iter()
        .filter(|p| contains_words(&got, &normalise(p)))
        .cloned()
        .collect();
    if !missing.is_empty() {
        Verdict::fail(format!(
            "expected an answer containing {}; {answer:?} lacks {}",
            quoted_list(all_of, "all of"),
            quoted_list(&missing, "all of")
        ))
    } else if !forbidden.is_empty() {
        Verdict::fail(format!(
            "expected an answer without {}; {answer:?} has {}",
            quoted_list(none_of, "any of"),
            quoted_list(&forbidden, "all of")
        ))
    } else {
        Verdict::pass(format!(
            "the answer {answer:?} contains {}",
            quoted_list(all_of, "all of")
        ))
    }
}

/// `needle` occurs in `hay` with no letter or digit right before or after it, so "63.99" is
/// not found in "163.99" nor "6" in "16".
fn contains_words(hay: &str, needle: &str) -> bool {
    if needle.is_empty() {
        return false;
    }
    let mut from = 0;
    while let Some(at) = hay[from..].find(needle) {
        let start = from + at;
        let end = start + needle.len();
        let before = hay[..start].chars().next_back();
        let after = hay[end..].chars().next();
        let bounded = |c: Option<char>| c.is_none_or(|c| !c.is_alphanumeric());
        if bounded(before) && bounded(after) {
            return true;
        }
        // Step past the first character of this match (which may be wider than one byte).
        from = start + hay[start..].chars().next().map_or(1, char::len_utf8);
    }
    false
}

/// `"a"`, or `one of ["a", "b"]` with `which` saying how the items combine ("one of", "all of").
fn quoted_list(items: &[String], which: &str) -> String {
    match items {
        [] => "nothing".to_string(),
        [one] => format!("{one:?}"),
        many => {
            let parts: Vec<String> = many.iter().map(|s| format!("{s:?}")).collect();
            format!("{which} [{}]", parts.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::evaluate::{Evaluator, Outcome, evaluate};

    fn answer(a: &str) -> Outcome {
        Outcome {
            answer: Some(a.to_string()),
            ..Outcome::default()
        }
    }

    fn strings(items: &[&str]) -> Vec<String> {
        items.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn normalise_ignores_case_space_quotes_and_a_final_full_stop() {
        assert_eq!(normalise("  \"The  Silent Harbor\". "), "the silent harbor");
        assert_eq!(normalise("$63.99"), "$63.99");
        assert_eq!(normalise(""), "");
    }

    #[test]
    fn answer_exact_accepts_any_listed_form_and_names_both_sides_when_wrong() {
        let e = Evaluator::AnswerExact {
            any_of: strings(&["6", "six"]),
        };
        assert!(evaluate(&e, &answer("Six.")).pass);
        assert!(evaluate(&e, &answer(" 6 ")).pass);
        let v = evaluate(&e, &answer("7"));
        assert!(!v.pass);
        assert!(
            v.reason.contains("\"6\"") && v.reason.contains("\"7\""),
            "{}",
            v.reason
        );
        let none = evaluate(&e, &Outcome::default());
        assert!(!none.pass && none.reason.contains("no answer"));
    }

    #[test]
    fn answer_contains_needs_whole_words_and_refuses_forbidden_phrases() {
        let e = Evaluator::AnswerContains {
            all_of: strings(&["$63.99"]),
            none_of: strings(&["$41.99"]),
        };
        assert!(evaluate(&e, &answer("It costs $63.99.")).pass);
        assert!(!evaluate(&e, &answer("It costs $163.99")).pass);
        assert!(!evaluate(&e, &answer("$63.999")).pass);
        let hedge = evaluate(&e, &answer("$63.99 or $41.99"));
        assert!(
            !hedge.pass && hedge.reason.contains("$41.99"),
            "{}",
            hedge.reason
        );
        let e = Evaluator::AnswerContains {
            all_of: strings(&["6"]),
            none_of: vec![],
        };
        assert!(!evaluate(&e, &answer("16 reviews")).pass);
        assert!(evaluate(&e, &answer("6 reviews")).pass);
        let both = Evaluator::AnswerContains {
            all_of: strings(&["Commuter mountain bike", "$290"]),
            none_of: vec![],
        };
        let v = evaluate(&both, &answer("The Commuter mountain bike"));
        assert!(!v.pass);
        assert!(
            v.reason.contains("all of [") && v.reason.contains("lacks \"$290\""),
            "{}",
            v.reason
        );
    }

    #[test]
    fn contains_words_steps_over_multibyte_characters() {
        assert!(contains_words("– must go", "must go"));
        assert!(!contains_words("ééx", "é"));
        assert!(contains_words("é é", "é"));
    }
}
