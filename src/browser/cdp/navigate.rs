//! Navigation: opening an address (through our own [`Navigator`]
//! connection) and moving in the tab's history.

use std::sync::atomic::Ordering;
use std::time::Duration;

use chromiumoxide::cdp::browser_protocol::page::{
    GetNavigationHistoryParams, NavigateToHistoryEntryParams,
};

use super::Actor;
use crate::browser::BrowserError;
use crate::browser::navigator::{Navigator, RawError};
use crate::browser::url::{explain_net_error, normalize_url};
use crate::domain::Action;

impl Actor {
    /// Opens `url` in the active tab, answering once the navigation commits
    /// (see [`Navigator`] for why not through chromiumoxide).
    pub(super) async fn navigate(&mut self, url: &str) -> Result<(), BrowserError> {
        let url = normalize_url(url)?;
        if !self.alive.load(Ordering::SeqCst) {
            return Err(BrowserError::Closed);
        }
        let bound = self.options.navigation_timeout;
        let target = self.tab().target.inner().clone();
        if self.navigator.is_none() {
            let ws = self.chromium.websocket_address().clone();
            // Bounded like any other DevTools call: the first `goto` must not
            // hang on a browser that is alive but frozen.
            let connect_bound = self.options.call_timeout;
            let nav = Navigator::connect(&ws, connect_bound)
                .await
                .map_err(|e| self.raw_error("connecting for navigation", e, connect_bound))?;
            self.navigator = Some(nav);
        }
        let Some(nav) = self.navigator.as_mut() else {
            return Err(BrowserError::Closed);
        };
        match nav.navigate(&target, &url, bound).await {
            Ok(None) => Ok(()),
            Ok(Some(error)) => Err(BrowserError::Navigation {
                reason: explain_net_error(&error),
                url,
            }),
            Err(RawError::Timeout) => {
                nav.stop_loading(&target, Duration::from_secs(1)).await;
                Err(BrowserError::Navigation {
                    url,
                    reason: format!(
                        "the server sent no response within {}s; check that it is up, or raise --page-timeout",
                        bound.as_secs_f64()
                    ),
                })
            }
            Err(e) => {
                self.navigator = None;
                Err(self.raw_error("navigation", e, bound))
            }
        }
    }

    /// `after` is the bound the failed call had, so a timeout names it.
    fn raw_error(&self, what: &str, e: RawError, after: Duration) -> BrowserError {
        match e {
            _ if !self.alive.load(Ordering::SeqCst) => BrowserError::Closed,
            RawError::Timeout => BrowserError::Timeout {
                what: what.to_string(),
                after,
            },
            RawError::Closed(reason) | RawError::Protocol(reason) => BrowserError::Protocol {
                what: what.to_string(),
                reason,
            },
        }
    }

    pub(super) async fn history(&self, delta: i64, action: &Action) -> Result<(), BrowserError> {
        let page = &self.tab().page;
        let history = self
            .call(
                "Page.getNavigationHistory",
                page.execute(GetNavigationHistoryParams::default()),
            )
            .await?
            .result;
        let index = history.current_index + delta;
        let entry = usize::try_from(index)
            .ok()
            .and_then(|i| history.entries.get(i))
            .ok_or_else(|| BrowserError::Action {
                action: action.to_string(),
                reason: if delta < 0 {
                    "there is no earlier page in this tab's history".into()
                } else {
                    "there is no later page in this tab's history".into()
                },
            })?;
        self.page_call(
            "Page.navigateToHistoryEntry",
            page.execute(NavigateToHistoryEntryParams::new(entry.id)),
        )
        .await?;
        Ok(())
    }
}
