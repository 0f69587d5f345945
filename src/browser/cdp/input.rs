//! Acting on elements as a person would: locating the live node behind an
//! element id, then mouse events, typed text, key presses and select options.

use chromiumoxide::cdp::browser_protocol::input::{
    DispatchKeyEventParams, DispatchKeyEventType, DispatchMouseEventParams, DispatchMouseEventType,
    InsertTextParams, MouseButton,
};

use super::Actor;
use crate::browser::BrowserError;
use crate::browser::extract::{self, Outcome, Target};
use crate::browser::keys::{KeyEventKind, key_events};
use crate::domain::{Action, ElementId};

impl Actor {
    /// The live node behind `id`, checked against the latest observation.
    pub(super) async fn target(
        &self,
        id: ElementId,
        action: &Action,
    ) -> Result<Target, BrowserError> {
        let tab = self.tab();
        let (Some(known), Some(world)) = (&tab.known, tab.world) else {
            return Err(BrowserError::NotObserved(id));
        };
        if !known.contains(&id) {
            return Err(BrowserError::UnknownElement {
                id,
                known: known.clone(),
            });
        }
        let target: Target = match self
            .call_function(
                world,
                extract::TARGET,
                vec![serde_json::json!(id.0)],
                "locating the element",
            )
            .await
        {
            Ok(t) => t,
            // The isolated world dies with its document.
            Err(BrowserError::Protocol { .. }) => {
                return Err(gone(action, "the page changed since it was observed"));
            }
            Err(e) => return Err(e),
        };
        if !target.ok {
            let why = match target.reason.as_deref() {
                Some("hidden") => "the element is no longer visible",
                _ => "the element is no longer on the page",
            };
            return Err(gone(action, why));
        }
        if target.disabled && !matches!(action, Action::Hover { .. }) {
            return Err(BrowserError::Action {
                action: action.to_string(),
                reason: format!("element [{id}] is disabled; something else must enable it first"),
            });
        }
        Ok(target)
    }

    pub(super) async fn mouse(
        &self,
        kind: DispatchMouseEventType,
        x: f64,
        y: f64,
        buttons: i64,
    ) -> Result<(), BrowserError> {
        let mut params = DispatchMouseEventParams::new(kind.clone(), x, y);
        if kind != DispatchMouseEventType::MouseMoved {
            params.button = Some(MouseButton::Left);
            params.click_count = Some(1);
        }
        params.buttons = Some(buttons);
        self.page_call("Input.dispatchMouseEvent", self.tab().page.execute(params))
            .await?;
        Ok(())
    }

    pub(super) async fn click_at(&self, x: f64, y: f64) -> Result<(), BrowserError> {
        self.mouse(DispatchMouseEventType::MouseMoved, x, y, 0)
            .await?;
        self.mouse(DispatchMouseEventType::MousePressed, x, y, 1)
            .await?;
        self.mouse(DispatchMouseEventType::MouseReleased, x, y, 0)
            .await
    }

    pub(super) async fn type_text(
        &self,
        id: ElementId,
        text: &str,
        enter: bool,
        action: &Action,
    ) -> Result<(), BrowserError> {
        let target = self.target(id, action).await?;
        if !target.editable {
            return Err(BrowserError::Action {
                action: action.to_string(),
                reason: format!(
                    "element [{id}] ({}) does not take text; type into a textbox",
                    target.tag.as_deref().unwrap_or("?").to_lowercase()
                ),
            });
        }
        // Click first, as a person would: some fields only wake up on focus.
        self.click_at(target.x, target.y).await?;
        let world = self.world_or_new().await?;
        let prepared: Outcome = self
            .call_function(
                world,
                extract::PREPARE_TYPING,
                vec![serde_json::json!(id.0)],
                "focusing the field",
            )
            .await?;
        if !prepared.ok {
            return Err(gone(action, "the field is no longer on the page"));
        }
        if text.is_empty() {
            if prepared.had > 0 {
                self.keys("Backspace").await?;
            }
        } else {
            self.page_call(
                "Input.insertText",
                self.tab().page.execute(InsertTextParams::new(text)),
            )
            .await?;
        }
        if enter {
            self.keys("Enter").await?;
        }
        Ok(())
    }

    pub(super) async fn select(
        &self,
        id: ElementId,
        option: &str,
        action: &Action,
    ) -> Result<(), BrowserError> {
        // Locating first gives the same errors as other element actions.
        self.target(id, action).await?;
        let world = self.world_or_new().await?;
        let outcome: Outcome = self
            .call_function(
                world,
                extract::SELECT,
                vec![serde_json::json!(id.0), serde_json::json!(option)],
                "choosing the option",
            )
            .await?;
        if outcome.ok {
            return Ok(());
        }
        let reason = match outcome.reason.as_deref() {
            Some("no_option") => format!(
                "[{id}] has no option `{option}`; its options are {}",
                outcome
                    .options
                    .iter()
                    .map(|o| format!("`{o}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Some("not_select") => format!(
                "[{id}] is a {} element, not a select; click it and then click the option",
                outcome.tag.as_deref().unwrap_or("?").to_lowercase()
            ),
            Some("disabled_option") => format!("option `{option}` of [{id}] is disabled"),
            _ => "the select is no longer on the page".to_string(),
        };
        Err(BrowserError::Action {
            action: action.to_string(),
            reason,
        })
    }

    pub(super) async fn press(&self, combo: &str, action: &Action) -> Result<(), BrowserError> {
        self.keys(combo).await.map_err(|e| match e {
            BrowserError::Action { reason, .. } => BrowserError::Action {
                action: action.to_string(),
                reason,
            },
            other => other,
        })
    }

    pub(super) async fn keys(&self, combo: &str) -> Result<(), BrowserError> {
        let events = key_events(combo).map_err(|reason| BrowserError::Action {
            action: format!("press [{combo}]"),
            reason,
        })?;
        for event in events {
            let kind = match event.kind {
                KeyEventKind::Down => DispatchKeyEventType::KeyDown,
                KeyEventKind::RawDown => DispatchKeyEventType::RawKeyDown,
                KeyEventKind::Up => DispatchKeyEventType::KeyUp,
            };
            let mut params = DispatchKeyEventParams::new(kind);
            params.key = Some(event.key);
            params.code = Some(event.code);
            params.windows_virtual_key_code = Some(event.key_code);
            params.native_virtual_key_code = Some(event.key_code);
            params.modifiers = Some(event.modifiers);
            params.unmodified_text = event.text.clone();
            params.text = event.text;
            if !event.commands.is_empty() {
                params.commands = Some(event.commands);
            }
            self.page_call("Input.dispatchKeyEvent", self.tab().page.execute(params))
                .await?;
        }
        Ok(())
    }
}

pub(super) fn gone(action: &Action, why: &str) -> BrowserError {
    BrowserError::Action {
        action: action.to_string(),
        reason: format!("{why}; observe again and use the new ids"),
    }
}
