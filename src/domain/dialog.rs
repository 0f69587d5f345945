//! JavaScript dialogs (`alert`, `confirm`, `prompt`, `beforeunload`) as the
//! agent sees them.
//!
//! A dialog is not part of the page: while one is open the page's scripts
//! stand still and nothing in it can be read or clicked. So an open dialog is
//! its own block of the observation, and the only actions that work are
//! answering it (`accept_dialog [text]`, `dismiss_dialog`).

use std::fmt;

use serde::{Deserialize, Serialize};

/// Which of the browser's dialogs a page opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DialogKind {
    /// A message with one button: nothing to decide.
    Alert,
    /// A yes/no question ("Delete this listing?").
    Confirm,
    /// A question answered with text.
    Prompt,
    /// "Leave this page?": the page has changes it would lose.
    Beforeunload,
}

impl DialogKind {
    pub fn as_str(self) -> &'static str {
        match self {
            DialogKind::Alert => "alert",
            DialogKind::Confirm => "confirm",
            DialogKind::Prompt => "prompt",
            DialogKind::Beforeunload => "beforeunload",
        }
    }

    /// Whether answering it decides something: every kind but an alert,
    /// whose only button acknowledges what was already done.
    pub fn decides(self) -> bool {
        self != DialogKind::Alert
    }
}

impl fmt::Display for DialogKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A dialog a page opened.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dialog {
    pub kind: DialogKind,
    /// What it says (empty for a `beforeunload`, whose text the browser
    /// writes itself).
    pub message: String,
    /// The text a prompt offers before anyone types.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub default_text: Option<String>,
    /// The action that opened it (`click [4]`), when it came from one; a
    /// dialog a page opens while loading or from a timer has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub opened_by: Option<String>,
}

impl Dialog {
    /// A confirm that says `message`, opened by no action: what unit tests
    /// put in front of the code that answers dialogs.
    #[cfg(test)]
    pub fn confirm(message: &str) -> Dialog {
        Dialog {
            kind: DialogKind::Confirm,
            message: message.into(),
            default_text: None,
            opened_by: None,
        }
    }

    /// The line of the observation's text form for an open dialog:
    /// `Dialog: confirm "Delete this listing?"`.
    pub fn line(&self) -> String {
        let mut out = format!("Dialog: {} {:?}", self.kind, one_line(&self.message));
        if let Some(default) = &self.default_text {
            out.push_str(&format!(" default {:?}", one_line(default)));
        }
        out
    }

    /// The line for a dialog that was answered without asking anyone (an
    /// alert), shown once in the next observation.
    pub fn note(&self) -> String {
        format!(
            "Note: the page showed {} {:?}; it was accepted automatically",
            self.kind,
            one_line(&self.message)
        )
    }

    /// The short form for refusals and the TUI: `confirm "Delete this listing?"`.
    pub fn short(&self) -> String {
        format!("{} {:?}", self.kind, one_line(&self.message))
    }
}

/// How a description of an answer names the dialog: `the confirm dialog
/// "Delete this listing?"`, or `the dialog` when the page shows none.
pub fn the_dialog(dialog: Option<&Dialog>) -> String {
    match dialog {
        Some(d) if d.message.trim().is_empty() => format!("the {} dialog", d.kind),
        Some(d) => format!("the {} dialog {:?}", d.kind, one_line(&d.message)),
        None => "the dialog".into(),
    }
}

fn one_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dialog(kind: DialogKind, message: &str) -> Dialog {
        Dialog {
            kind,
            message: message.into(),
            default_text: None,
            opened_by: None,
        }
    }

    #[test]
    fn an_open_dialog_reads_as_its_kind_and_message() {
        assert_eq!(
            dialog(DialogKind::Confirm, "Delete this\nlisting?").line(),
            "Dialog: confirm \"Delete this listing?\""
        );
        let mut prompt = dialog(DialogKind::Prompt, "Your name?");
        prompt.default_text = Some("Guest".into());
        assert_eq!(
            prompt.line(),
            "Dialog: prompt \"Your name?\" default \"Guest\""
        );
        assert_eq!(
            dialog(DialogKind::Alert, "Saved \"x\"").note(),
            "Note: the page showed alert \"Saved \\\"x\\\"\"; it was accepted automatically"
        );
    }

    #[test]
    fn only_an_alert_decides_nothing() {
        assert!(!DialogKind::Alert.decides());
        for kind in [
            DialogKind::Confirm,
            DialogKind::Prompt,
            DialogKind::Beforeunload,
        ] {
            assert!(kind.decides(), "{kind}");
        }
    }

    #[test]
    fn json_names_the_kind_in_lowercase_and_leaves_out_what_is_unknown() {
        let json = serde_json::to_value(dialog(DialogKind::Beforeunload, "")).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"kind": "beforeunload", "message": ""})
        );
        let back: Dialog = serde_json::from_value(json).unwrap();
        assert_eq!(back.kind, DialogKind::Beforeunload);
    }
}
