//! Waiting for the page to settle after an action: what the action set off
//! (a navigation, requests, timers, DOM changes), then a quiet period.

use std::time::{Duration, Instant};

use chromiumoxide::cdp::js_protocol::runtime::EvaluateParams;

use super::script::{decode, script_error};
use super::{Actor, within};
use crate::browser::dialog;
use crate::browser::extract;
use crate::browser::{BrowserError, Settle};
use crate::domain::Action;

impl Actor {
    /// Opens the page's window for tracking what `action` sets off (see
    /// `js/settle.js`) and returns the instant the action starts: requests
    /// from then on are the action's.
    pub(super) async fn mark(&self, action: &Action) -> Instant {
        let in_page = matches!(
            action,
            Action::Click { .. }
                | Action::Hover { .. }
                | Action::Type { .. }
                | Action::Select { .. }
                | Action::Press { .. }
                | Action::Scroll { .. }
        );
        if in_page {
            // A page that cannot be evaluated still gets the action;
            // settling then goes by what the network shows.
            let _ = self.page_activity(true).await;
        }
        Instant::now()
    }

    /// One evaluation of `js/settle.js` in the page's main world.
    async fn page_activity(&self, mark: bool) -> Result<PageActivity, BrowserError> {
        const WHAT: &str = "reading whether the page settled";
        let window = self.options.quiet_period.as_millis();
        let mut params = EvaluateParams::new(format!("({})({mark}, {window})", extract::SETTLE));
        params.return_by_value = Some(true);
        // Short: during a navigation the call can hang until the new
        // document exists, and the loop will simply look again.
        let bound = Duration::from_millis(1000).min(self.options.call_timeout);
        let call = within(&self.alive, WHAT, bound, self.tab().page.execute(params));
        let reply = dialog::unblocked(&self.tab().dialogs, call).await?;
        if let Some(ex) = reply.result.exception_details {
            return Err(script_error(WHAT, &ex));
        }
        decode(WHAT, reply.result.result.value)
    }

    /// Waits for what the action started at `acted` set off: a navigation
    /// (until the document has loaded), requests it began, timers it
    /// scheduled, DOM changes; then for the quiet period without any of
    /// them, or until `bound` runs out. The quiet period counts from the
    /// end of the action at the earliest: what a handler starts shows a
    /// moment later (the next task, a DevTools event in transit).
    pub(super) async fn settle(
        &self,
        acted: Instant,
        bound: Duration,
    ) -> Result<Settle, BrowserError> {
        let started = Instant::now();
        let deadline = started + bound;
        loop {
            let activity = self.page_activity(false).await;
            let now = Instant::now();
            let quiet_at = match activity {
                Err(BrowserError::Closed) => return Err(BrowserError::Closed),
                Err(BrowserError::DialogOpen { .. }) => return Ok(Settle::Dialog),
                // A navigation in progress replaces the context: not settled.
                Err(_) => None,
                Ok(a) if !a.loaded() || a.timers > 0 => None,
                Ok(a) => self.tab().net.idle_since(acted).map(|net| {
                    let idle = Duration::try_from_secs_f64(a.idle / 1000.0).unwrap_or_default();
                    let dom = now.checked_sub(idle).unwrap_or(started);
                    net.max(dom).max(started) + self.options.quiet_period
                }),
            };
            match quiet_at {
                Some(at) if at <= now => return Ok(Settle::Quiet),
                _ if now >= deadline => return Ok(Settle::Deadline),
                // Look again when the quiet period would be over.
                Some(at) => tokio::time::sleep((at - now).clamp(MIN_LOOK, LOOK_EVERY)).await,
                None => tokio::time::sleep(LOOK_EVERY).await,
            }
        }
    }
}

/// How often settling looks at a busy page: each look is one evaluation, and
/// finer steps would only add load to a page that is still working.
const LOOK_EVERY: Duration = Duration::from_millis(15);

/// The shortest pause between looks.
const MIN_LOOK: Duration = Duration::from_millis(2);

/// What `js/settle.js` reports.
#[derive(Debug, serde::Deserialize)]
struct PageActivity {
    ready: String,
    /// Milliseconds since the last DOM mutation or tracked timer.
    idle: f64,
    /// Timers the action scheduled that have not fired yet.
    timers: u32,
}

impl PageActivity {
    /// Interactive is enough: the DOM is parsed, and what still loads
    /// (images, stalled hosts) shows in the network instead.
    fn loaded(&self) -> bool {
        matches!(self.ready.as_str(), "complete" | "interactive")
    }
}
