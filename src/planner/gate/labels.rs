//! Risks read from the observation alone: the label of the element an
//! action touches, where a link leads, a password field, a `goto`'s host.

use super::GateRules;
use super::navigation::host_of;
use super::words::{IRREVERSIBLE, PUBLISHING, has_word};
use crate::domain::{Action, Observation};

/// Why an action is risky, if it is.
pub fn risks(action: &Action, obs: &Observation, rules: &GateRules) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(id) = action.element()
        && let Some(el) = obs.element(id)
    {
        let label = format!("{} {}", el.name, el.value.as_deref().unwrap_or(""));
        if matches!(action, Action::Click { .. }) {
            if let Some(word) = IRREVERSIBLE.iter().find(|w| has_word(&label, w)) {
                out.push(format!(
                    "clicking [{id}] \"{}\" may {word} something that cannot be undone",
                    el.name
                ));
            }
            // A form that POSTs a comment, reply or review publishes it, though
            // its button names none of the words above.
            if el.role == "button"
                && el.in_post_form()
                && let Some(word) = PUBLISHING.iter().find(|w| has_word(&label, w))
            {
                out.push(format!(
                    "clicking [{id}] \"{}\" submits a form that may publish a {word}",
                    el.name
                ));
            }
            if let Some(href) = &el.href
                && let Some(host) = host_of(href)
                && !rules.allows_host(&host)
            {
                out.push(format!(
                    "[{id}] leads to {host}, outside the allowed domains"
                ));
            }
        }
        if matches!(action, Action::Type { .. }) && el.is_password() {
            out.push(format!("typing into the password field [{id}]"));
        }
    }
    if let Action::Goto { url } = action {
        match host_of(url) {
            Some(host) if !rules.allows_host(&host) => out.push(format!(
                "{host} is outside the allowed domains ({})",
                rules.allowed_domains.join(", ")
            )),
            _ => {}
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::ElementId;
    use crate::planner::gate::fixtures::{click, el, guarded, page};
    use crate::planner::gate::{GateVerdict, assess};

    #[test]
    fn placing_an_order_is_risky_and_guarded_asks() {
        let v = assess(&click(0), &page(), None, &[], None, &guarded());
        let GateVerdict::Ask { reasons } = v else {
            panic!("{v:?}")
        };
        assert!(reasons[0].contains("Place order"), "{reasons:?}");
    }

    #[test]
    fn a_post_form_that_publishes_a_comment_is_risky_a_comments_link_is_not() {
        let mut comment = el(0, "button", "Comment");
        comment.form_method = Some("post".into());
        let obs = Observation {
            url: "http://127.0.0.1:8080/post/3".into(),
            elements: vec![comment, el(1, "link", "Comments (12)")],
            ..Observation::default()
        };
        let r = risks(&click(0), &obs, &guarded());
        assert_eq!(r.len(), 1, "{r:?}");
        assert!(r[0].contains("may publish a comment"), "{r:?}");
        assert!(risks(&click(1), &obs, &guarded()).is_empty());
    }

    #[test]
    fn ordinary_clicks_pass_in_guarded_mode() {
        assert_eq!(
            assess(&click(1), &page(), None, &[], None, &guarded()),
            GateVerdict::Execute
        );
        assert_eq!(
            assess(&click(5), &page(), None, &[], None, &guarded()),
            GateVerdict::Execute,
            "add to cart can be undone"
        );
    }

    #[test]
    fn typing_a_password_is_risky() {
        let a = Action::Type {
            id: ElementId(3),
            text: "x".into(),
            enter: false,
        };
        assert!(matches!(
            assess(&a, &page(), None, &[], None, &guarded()),
            GateVerdict::Ask { .. }
        ));
    }
}
