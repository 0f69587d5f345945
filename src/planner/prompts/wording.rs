//! How actions and imagined chains are put into words for a model: the
//! element an action acts on, a numbered chain with its predicted changes,
//! and the referring sentences Dreamer-7B was trained on.

use crate::domain::dialog::the_dialog;
use crate::domain::{Action, ImaginedStep, Observation};

/// `1. click [3] (the button "Add to cart")\n   Predicted change: ...` lines;
/// an action in words as its sentence.
pub fn chain_text(chain: &[ImaginedStep], obs: &Observation) -> String {
    // An unreadable imagined step (shown in the views) tells a model nothing.
    chain
        .iter()
        .filter(|s| s.action.is_some() || s.said.is_some())
        .enumerate()
        .map(|(i, s)| {
            // Only the first step acts on the real page, whose elements
            // `obs` lists.
            let target = s
                .action
                .as_ref()
                .filter(|_| i == 0)
                .and_then(|a| describe_target(a, obs));
            let action = match target {
                Some(target) => format!("{} ({target})", s.text()),
                None => s.text(),
            };
            let change = s.change.trim();
            if change.is_empty() {
                format!("{}. {action}", i + 1)
            } else {
                format!("{}. {action}\n   Predicted change: {change}", i + 1)
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// How the Dreamer-7B form words an imagined step: the candidate by its
/// element on the real page, a later step by the imagined policy's sentence.
pub(super) fn step_description(step: &ImaginedStep, obs: &Observation) -> String {
    match (&step.action, &step.said) {
        (Some(action), _) => action_description(action, obs),
        (None, Some(words)) => words.clone(),
        (None, None) => "an action that could not be read".to_string(),
    }
}

/// `the button "Add to cart"` for an action's element.
pub fn describe_target(action: &Action, obs: &Observation) -> Option<String> {
    let el = obs.element(action.element()?)?;
    Some(format!("the {} \"{}\"", el.role, el.name))
}

/// A referring description of an action, as Dreamer-7B's training data words it.
pub fn action_description(action: &Action, obs: &Observation) -> String {
    let target = describe_target(action, obs).unwrap_or_else(|| "the page".into());
    match action {
        Action::Click { .. } => format!("clicking on {target}"),
        Action::Hover { .. } => format!("hovering over {target}"),
        Action::Type { text, enter, .. } => format!(
            "typing \"{text}\" into {target}{}",
            if *enter { " and pressing Enter" } else { "" }
        ),
        Action::Select { option, .. } => format!("selecting \"{option}\" in {target}"),
        Action::Press { keys } => format!("pressing {keys}"),
        Action::Scroll { direction } => format!("scrolling {}", direction.as_str()),
        Action::Goto { url } => format!("going to {url}"),
        Action::GoBack => "going back to the previous page".into(),
        Action::GoForward => "going forward to the next page".into(),
        Action::NewTab => "opening a new tab".into(),
        Action::TabFocus { index } => format!("switching to tab {index}"),
        Action::CloseTab => "closing the current tab".into(),
        Action::Stop { .. } => "stopping".into(),
        Action::AcceptDialog { text: None } => {
            format!("accepting {}", the_dialog(obs.dialog.as_ref()))
        }
        Action::AcceptDialog { text: Some(text) } => {
            format!(
                "answering {} with \"{text}\"",
                the_dialog(obs.dialog.as_ref())
            )
        }
        Action::DismissDialog => format!("dismissing {}", the_dialog(obs.dialog.as_ref())),
    }
}
