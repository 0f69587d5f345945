//! What the network of a tab is doing, from the DevTools Network domain, and
//! the request blocking behind `--local-only`.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::lock::lock;

use chromiumoxide::cdp::browser_protocol::network::{
    BlockPattern, EventLoadingFailed, EventLoadingFinished, EventRequestWillBeSent, ResourceType,
    SetBlockedUrLsParams,
};
use chromiumoxide::cdp::browser_protocol::page::{
    ClientNavigationDisposition, EventFrameDetached, EventFrameRequestedNavigation,
    EventFrameStartedLoading, EventFrameStoppedLoading,
};
use chromiumoxide::error::CdpError;
use chromiumoxide::page::Page;
use futures::StreamExt;

/// What a tab's network and frames are doing, from DevTools events.
#[derive(Default)]
pub struct NetTracker {
    state: Mutex<NetState>,
}

struct NetState {
    /// Request id → when it started.
    inflight: HashMap<String, Instant>,
    /// Frames that asked to navigate or are loading → since when.
    loading: HashMap<String, Instant>,
    /// The tab's top frame (its id is the target's): its navigation is
    /// always waited for; a subframe only until it stalls.
    main_frame: Option<String>,
    last_change: Instant,
}

impl Default for NetState {
    fn default() -> Self {
        NetState {
            inflight: HashMap::new(),
            loading: HashMap::new(),
            main_frame: None,
            last_change: Instant::now(),
        }
    }
}

/// A request in flight this long is a long poll, a stream or a dead host:
/// waiting for it would only ever end at the deadline.
const STALLED: Duration = Duration::from_secs(2);

/// Requests that can change what the page shows. Images, fonts, media,
/// pings and favicons do not change the element list, and some never report
/// their end, so they are not waited for.
fn matters(kind: Option<&ResourceType>) -> bool {
    matches!(
        kind,
        None | Some(
            ResourceType::Document
                | ResourceType::Stylesheet
                | ResourceType::Script
                | ResourceType::Xhr
                | ResourceType::Fetch
        )
    )
}

impl NetTracker {
    /// Applies `f`; it says whether anything waited for changed (the end of
    /// an image or a ping does not count as activity).
    fn update(&self, f: impl FnOnce(&mut NetState) -> bool) {
        // A poisoned lock only means another updater panicked mid-insert;
        // the state is still usable for a heuristic.
        let mut s = lock(&self.state);
        if f(&mut s) {
            s.last_change = Instant::now();
        }
    }

    /// When the network last changed, if it is idle in the terms of an
    /// action made at `acted`: no frame loading or about to navigate, and no
    /// request that started at or after `acted` still in flight (but stalled
    /// ones). Requests the page had already begun (a prefetch, a long poll)
    /// are not the action's doing and are not waited for.
    pub fn idle_since(&self, acted: Instant) -> Option<Instant> {
        let s = lock(&self.state);
        // Saved pages and real sites are full of ad and tracker frames that
        // start loading and never report stopping (blocked hosts, frames torn
        // down mid-load): like a stalled request, such a frame is not the
        // action's doing after STALLED, nor one that began before the action.
        // The top frame's navigation always is.
        let busy = s.loading.iter().any(|(id, t)| {
            s.main_frame.as_ref() == Some(id) || (*t >= acted && t.elapsed() < STALLED)
        }) || s
            .inflight
            .values()
            .any(|t| *t >= acted && t.elapsed() < STALLED);
        (!busy).then_some(s.last_change)
    }
}

pub async fn track_network(page: &Page, tracker: Arc<NetTracker>) -> Result<(), CdpError> {
    let mut sent = page.event_listener::<EventRequestWillBeSent>().await?;
    let mut finished = page.event_listener::<EventLoadingFinished>().await?;
    let mut failed = page.event_listener::<EventLoadingFailed>().await?;
    let mut requested = page
        .event_listener::<EventFrameRequestedNavigation>()
        .await?;
    let mut started = page.event_listener::<EventFrameStartedLoading>().await?;
    let mut stopped = page.event_listener::<EventFrameStoppedLoading>().await?;
    let mut detached = page.event_listener::<EventFrameDetached>().await?;
    let main_frame = page.target_id().inner().clone();
    tracker.update(|s| {
        s.main_frame = Some(main_frame);
        false
    });
    tokio::spawn(async move {
        loop {
            tokio::select! {
                Some(e) = sent.next() => {
                    tracing::trace!(url = %e.request.url, "request");
                    if matters(e.r#type.as_ref()) {
                        let id = e.request_id.inner().clone();
                        tracker.update(|s| { s.inflight.entry(id).or_insert_with(Instant::now); true });
                    }
                }
                Some(e) = finished.next() => {
                    let id = e.request_id.inner().clone();
                    tracker.update(|s| s.inflight.remove(&id).is_some());
                }
                Some(e) = failed.next() => {
                    tracing::trace!(error = %e.error_text, "request failed");
                    let id = e.request_id.inner().clone();
                    tracker.update(|s| s.inflight.remove(&id).is_some());
                }
                // A form submission asks to navigate before any request is
                // sent: from here until the frame stops loading, not quiet.
                Some(e) = requested.next() => {
                    if e.disposition == ClientNavigationDisposition::CurrentTab {
                        let id = e.frame_id.inner().clone();
                        tracker.update(|s| { s.loading.insert(id, Instant::now()); true });
                    }
                }
                Some(e) = started.next() => {
                    let id = e.frame_id.inner().clone();
                    tracker.update(|s| { s.loading.entry(id).or_insert_with(Instant::now); true });
                }
                Some(e) = stopped.next() => {
                    let id = e.frame_id.inner().clone();
                    tracker.update(|s| s.loading.remove(&id).is_some());
                }
                // A frame removed while loading never reports stopping.
                Some(e) = detached.next() => {
                    let id = e.frame_id.inner().clone();
                    tracker.update(|s| s.loading.remove(&id).is_some());
                }
                else => break,
            }
        }
    });
    Ok(())
}

pub fn local_only_patterns() -> SetBlockedUrLsParams {
    let mut patterns = Vec::new();
    for scheme in ["http", "https", "ws", "wss"] {
        for host in ["localhost", "127.0.0.1", "\\[\\:\\:1\\]"] {
            patterns.push(BlockPattern::new(format!("{scheme}://{host}:*/*"), false));
        }
    }
    for scheme in ["http", "https", "ws", "wss"] {
        patterns.push(BlockPattern::new(format!("{scheme}://*:*/*"), true));
    }
    SetBlockedUrLsParams {
        url_patterns: Some(patterns),
    }
}
