//! Executing an action, and reading beforehand what it would set off.

use std::time::Instant;

use chromiumoxide::cdp::browser_protocol::input::DispatchMouseEventType;

use super::Actor;
use crate::browser::dialog;
use crate::browser::extract;
use crate::browser::{BrowserError, Execution, Settle};
use crate::domain::effects::KeyCombo;
use crate::domain::{Action, ActionEffects, ScrollDirection};

impl Actor {
    /// Executes `action`; one that opens a dialog ends as
    /// [`Settle::Dialog`], with the dialog remembered as its doing.
    pub(super) async fn execute(&mut self, action: &Action) -> Result<Execution, BrowserError> {
        let judged = self.last_effects.take();
        if let Some(open) = self.tab().dialogs.open()
            && let Some(refused) = dialog::refusal(action, &open)
        {
            return Err(refused);
        }
        let url_before = self.current_url().await.unwrap_or_default();
        if action.answers_dialog() {
            let tab = self.tab();
            dialog::answer(&tab.page, &tab.dialogs, action, self.options.call_timeout).await?;
            let started = Instant::now();
            let settle = self
                .settle(started, self.options.navigation_timeout)
                .await?;
            return self
                .finish(settle, started.elapsed().as_millis() as u64, &url_before)
                .await;
        }
        // The watch takes this action as the opener of a dialog that opens
        // while it runs or shortly after (a confirm from a timer).
        let effects = judged.filter(|(a, _)| a == action).map(|(_, e)| e);
        let dialogs = self.tab().dialogs.clone();
        dialogs.acting(action, effects);
        let done = self.act(action, &url_before).await;
        dialogs.acted();
        if self.tab().dialogs.open().is_none() {
            return done;
        }
        match done {
            Err(BrowserError::DialogOpen { .. }) => {
                self.finish(Settle::Dialog, 0, &url_before).await
            }
            Ok(execution) => Ok(Execution {
                settle: Settle::Dialog,
                ..execution
            }),
            Err(e) => Err(e),
        }
    }

    pub(super) async fn act(
        &mut self,
        action: &Action,
        url_before: &str,
    ) -> Result<Execution, BrowserError> {
        let url_before = url_before.to_string();
        let mut settle_bound = self.options.settle_timeout;
        let acted = self.mark(action).await;
        match action {
            Action::Click { id } => {
                let target = self.target(*id, action).await?;
                self.click_at(target.x, target.y).await?;
            }
            Action::Hover { id } => {
                let target = self.target(*id, action).await?;
                self.mouse(DispatchMouseEventType::MouseMoved, target.x, target.y, 0)
                    .await?;
            }
            Action::Type { id, text, enter } => self.type_text(*id, text, *enter, action).await?,
            Action::Select { id, option } => self.select(*id, option, action).await?,
            Action::Press { keys } => self.press(keys, action).await?,
            Action::Scroll { direction } => {
                let world = self.world_or_new().await?;
                let _: serde_json::Value = self
                    .call_function(
                        world,
                        extract::SCROLL,
                        vec![serde_json::json!(*direction == ScrollDirection::Down)],
                        "scroll",
                    )
                    .await?;
            }
            Action::Goto { url } => {
                // A `beforeunload` question holds the navigation.
                let dialogs = self.tab().dialogs.clone();
                dialog::unblocked(&dialogs, self.navigate(url)).await?;
                settle_bound = self.options.navigation_timeout;
            }
            Action::GoBack => {
                self.history(-1, action).await?;
                settle_bound = self.options.navigation_timeout;
            }
            Action::GoForward => {
                self.history(1, action).await?;
                settle_bound = self.options.navigation_timeout;
            }
            Action::NewTab => {
                let tab = self.blank_tab().await?;
                self.tabs.push(tab);
                self.active = self.tabs.len() - 1;
                self.activate().await?;
                return self.finish(Settle::Immediate, 0, &url_before).await;
            }
            Action::TabFocus { index } => {
                self.sync_tabs().await?;
                if *index >= self.tabs.len() {
                    return Err(BrowserError::NoSuchTab {
                        index: *index,
                        count: self.tabs.len(),
                    });
                }
                self.active = *index;
                self.activate().await?;
                return self.finish(Settle::Immediate, 0, &url_before).await;
            }
            Action::CloseTab => {
                let tab = self.tabs.remove(self.active);
                if let Some(nav) = self.navigator.as_mut() {
                    nav.forget(tab.target.inner());
                }
                self.closed.push(tab.target.clone());
                let _ = self.call("Page.close", tab.page.close()).await;
                if self.tabs.is_empty() {
                    let tab = self.blank_tab().await?;
                    self.tabs.push(tab);
                }
                self.active = self.tabs.len() - 1;
                self.activate().await?;
                return self.finish(Settle::Immediate, 0, &url_before).await;
            }
            Action::Stop { .. } | Action::AcceptDialog { .. } | Action::DismissDialog => {
                return self.finish(Settle::Immediate, 0, &url_before).await;
            }
        }
        let started = Instant::now();
        let settle = self.settle(acted, settle_bound).await?;
        // A click may have opened a tab; the agent follows it.
        if self.sync_tabs().await? {
            self.settle(Instant::now(), self.options.settle_timeout)
                .await?;
        }
        self.finish(settle, started.elapsed().as_millis() as u64, &url_before)
            .await
    }

    /// What `action` can set off, read in one evaluation against the live
    /// node behind its element (or the focused one, for a key press).
    pub(super) async fn effects(&self, action: &Action) -> Result<ActionEffects, BrowserError> {
        if action.answers_dialog() {
            return Ok(self.tab().dialogs.effects());
        }
        let (id, kind, key) = match action {
            Action::Click { id } => (Some(*id), "click", ""),
            Action::Hover { id } => (Some(*id), "hover", ""),
            Action::Select { id, .. } => (Some(*id), "select", ""),
            Action::Type { id, enter, .. } => {
                (Some(*id), "type", if *enter { "Enter" } else { "" })
            }
            Action::Press { keys } => {
                let combo = KeyCombo::parse(keys);
                let key = match combo.activation() {
                    Some("Enter") if combo.with_command() => "ModEnter",
                    Some(key) => key,
                    None => "",
                };
                (None, "press", key)
            }
            // Navigation and tab bookkeeping trigger nothing in the page.
            _ => return Ok(ActionEffects::default()),
        };
        let tab = self.tab();
        if let Some(id) = id
            && !tab.known.as_ref().is_some_and(|k| k.contains(&id))
        {
            // Executing it will fail the same way; nothing to judge.
            return Ok(ActionEffects::default());
        }
        let world = match (id, tab.world) {
            (_, Some(w)) => w,
            (None, None) => self.create_world().await?,
            (Some(id), None) => return Err(BrowserError::NotObserved(id)),
        };
        let id = id.map_or(-1, |id| i64::from(id.0));
        // The option a select chooses: a jump menu goes where it points.
        let option = match action {
            Action::Select { option, .. } => option.as_str(),
            _ => "",
        };
        let json: String = self
            .call_function(
                world,
                extract::EFFECTS,
                vec![
                    serde_json::json!(id),
                    serde_json::json!(kind),
                    serde_json::json!(key),
                    serde_json::json!(option),
                ],
                "reading what the action triggers",
            )
            .await?;
        serde_json::from_str(&json).map_err(|e| BrowserError::Protocol {
            what: "reading what the action triggers".into(),
            reason: format!("the script returned malformed data: {e}"),
        })
    }

    async fn finish(
        &mut self,
        settle: Settle,
        settle_ms: u64,
        url_before: &str,
    ) -> Result<Execution, BrowserError> {
        // The element table belongs to the observation before the action.
        for tab in &mut self.tabs {
            tab.known = None;
        }
        let url = self.current_url().await.unwrap_or_default();
        Ok(Execution {
            settle,
            settle_ms,
            navigated: url != url_before,
            url,
        })
    }

    async fn current_url(&self) -> Result<String, BrowserError> {
        Ok(self
            .call("the page url", self.tab().page.url())
            .await?
            .unwrap_or_default())
    }
}
