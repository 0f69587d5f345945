//! The Chromium adapter: one task owns the browser and serves requests.
//!
//! Owning the browser in one task means a caller that gives up on a request
//! (a cancelled plan, a closed UI) never leaves an action half-done: the task
//! finishes it, and the next request starts from a consistent state. Every
//! DevTools call is bounded by a timeout, and a dead connection turns every
//! later request into [`BrowserError::Closed`] at once.
//!
//! The actor's work is split by what it does: `start` launches Chromium,
//! `tabs` keeps the tab list, `observe` reads the page, `act` executes
//! an action (with `input`, `navigate` and `settle` beneath it), and
//! `script` runs our scripts in the page.

mod act;
mod input;
mod navigate;
mod observe;
mod script;
mod settle;
mod start;
mod tabs;

use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use async_trait::async_trait;
use chromiumoxide::browser::Browser as Chromium;
use chromiumoxide::cdp::browser_protocol::target::TargetId;
use chromiumoxide::cdp::js_protocol::runtime::{EvaluateParams, ExecutionContextId};
use chromiumoxide::error::CdpError;
use chromiumoxide::page::Page;
use tokio::sync::{mpsc, oneshot};

use self::script::script_error;
use self::start::{spawn_handler, start_chromium};
use super::dialog::{self, DialogWatch};
use super::launch::BrowserOptions;
use super::navigator::Navigator;
use super::network::NetTracker;
use super::process::OwnedChromium;
use super::{Browser, BrowserError, Execution, ObserveOptions, ObserveTiming};
use crate::domain::{Action, ActionEffects, ElementId, Observation};

type Reply<T> = oneshot::Sender<Result<T, BrowserError>>;

enum Request {
    Observe(ObserveOptions, Reply<(Observation, ObserveTiming)>),
    Execute(Action, Reply<Execution>),
    Effects(Action, Reply<ActionEffects>),
    Script(String, Reply<serde_json::Value>),
    Close(Reply<()>),
}

/// A real Chromium, launched for this run or attached to with `--cdp`.
pub struct CdpBrowser {
    requests: mpsc::Sender<Request>,
    version: String,
    pid: Option<u32>,
}

impl CdpBrowser {
    /// Launches Chromium with a fresh temporary profile, or attaches to the
    /// browser at `options.cdp_url`.
    pub async fn launch(options: &BrowserOptions) -> Result<CdpBrowser, BrowserError> {
        let alive = Arc::new(AtomicBool::new(true));
        let (chromium, handler, owned, attached) = match &options.cdp_url {
            Some(url) => {
                // For an http:// address chromiumoxide asks /json/version with its own
                // reqwest client, which panics unless a TLS provider is installed.
                crate::install_crypto_provider();
                let (b, h) = within(
                    &alive,
                    "the connection",
                    options.call_timeout,
                    Chromium::connect(url.clone()),
                )
                .await
                .map_err(|e| BrowserError::Connect {
                    url: url.clone(),
                    reason: e.to_string(),
                })?;
                (b, h, None, true)
            }
            None => {
                let (b, h, owned) = start_chromium(options).await?;
                (b, h, Some(owned), false)
            }
        };
        spawn_handler(handler, alive.clone());
        let pid = owned.as_ref().map(OwnedChromium::pid);

        let version = within(&alive, "Browser.getVersion", options.call_timeout, async {
            chromium.version().await
        })
        .await
        .map(|v| v.product)
        .unwrap_or_else(|_| "unknown".into());

        let mut actor = Actor {
            chromium,
            options: options.clone(),
            tabs: Vec::new(),
            active: 0,
            alive,
            attached,
            navigator: None,
            closed: Vec::new(),
            owned,
            last_effects: None,
        };
        actor.open_first_tab().await?;
        let (tx, rx) = mpsc::channel(8);
        tokio::spawn(actor.serve(rx));
        Ok(CdpBrowser {
            requests: tx,
            version,
            pid,
        })
    }

    /// The browser's process id, when we launched it.
    pub fn process_id(&self) -> Option<u32> {
        self.pid
    }

    /// The value of a JavaScript expression in the active tab's own world (the page's
    /// scripts and globals visible, promises awaited), for evaluators that read pages as
    /// the benchmarks' harnesses do; a throw is an error.
    pub async fn evaluate_in_page(
        &self,
        expression: &str,
    ) -> Result<serde_json::Value, BrowserError> {
        self.ask(|tx| Request::Script(expression.to_string(), tx))
            .await
    }

    async fn ask<T>(&self, make: impl FnOnce(Reply<T>) -> Request) -> Result<T, BrowserError> {
        let (tx, rx) = oneshot::channel();
        self.requests
            .send(make(tx))
            .await
            .map_err(|_| BrowserError::Closed)?;
        rx.await.map_err(|_| BrowserError::Closed)?
    }
}

#[async_trait]
impl Browser for CdpBrowser {
    async fn observe(
        &self,
        options: ObserveOptions,
    ) -> Result<(Observation, ObserveTiming), BrowserError> {
        self.ask(|tx| Request::Observe(options, tx)).await
    }

    async fn execute(&self, action: &Action) -> Result<Execution, BrowserError> {
        self.ask(|tx| Request::Execute(action.clone(), tx)).await
    }

    async fn effects(&self, action: &Action) -> Result<ActionEffects, BrowserError> {
        self.ask(|tx| Request::Effects(action.clone(), tx)).await
    }

    async fn version(&self) -> Result<String, BrowserError> {
        Ok(self.version.clone())
    }

    async fn close(&self) -> Result<(), BrowserError> {
        match self.ask(Request::Close).await {
            // Already gone is as closed as it gets.
            Err(BrowserError::Closed) => Ok(()),
            other => other,
        }
    }
}

/// Runs one DevTools call under a timeout, mapping failures to our errors.
async fn within<T>(
    alive: &AtomicBool,
    what: &str,
    after: Duration,
    call: impl Future<Output = Result<T, CdpError>>,
) -> Result<T, BrowserError> {
    if !alive.load(Ordering::SeqCst) {
        return Err(BrowserError::Closed);
    }
    match tokio::time::timeout(after, call).await {
        Err(_) if !alive.load(Ordering::SeqCst) => Err(BrowserError::Closed),
        Err(_) => Err(BrowserError::Timeout {
            what: what.to_string(),
            after,
        }),
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(if !alive.load(Ordering::SeqCst) || is_disconnect(&e) {
            BrowserError::Closed
        } else {
            BrowserError::Protocol {
                what: what.to_string(),
                reason: e.to_string(),
            }
        }),
    }
}

/// Only a broken socket or channel means the browser is gone. `NoResponse`
/// does not: chromiumoxide also gives it when it drops a command whose
/// context went away (an evaluation during a navigation).
fn is_disconnect(e: &CdpError) -> bool {
    matches!(e, CdpError::Ws(_) | CdpError::ChannelSendError(_))
}

struct TabState {
    page: Page,
    target: TargetId,
    net: Arc<NetTracker>,
    /// The tab's JavaScript dialogs, which hold its renderer while open.
    dialogs: Arc<DialogWatch>,
    /// The isolated world of this tab's latest observation, where its node
    /// table lives; gone when the document changes.
    world: Option<ExecutionContextId>,
    /// The element ids of this tab's latest observation.
    known: Option<Vec<ElementId>>,
}

struct Actor {
    chromium: Chromium,
    options: BrowserOptions,
    tabs: Vec<TabState>,
    active: usize,
    alive: Arc<AtomicBool>,
    attached: bool,
    /// Opened at the first navigation.
    navigator: Option<Navigator>,
    /// Tabs we closed: Chromium keeps listing a target for a moment after
    /// `Page.close` answers, and re-adopting it would hand us a dead page.
    closed: Vec<TargetId>,
    /// The process and profile of a browser we launched; ended (and the
    /// profile removed) when the actor closes or is dropped.
    owned: Option<OwnedChromium>,
    /// The effects last read for an action, until the next observation: if
    /// executing that action opens a dialog, accepting it is judged by them.
    last_effects: Option<(Action, ActionEffects)>,
}

impl Actor {
    async fn serve(mut self, mut requests: mpsc::Receiver<Request>) {
        while let Some(request) = requests.recv().await {
            match request {
                Request::Observe(options, reply) => {
                    let _ = reply.send(self.observe(options).await);
                }
                Request::Execute(action, reply) => {
                    let _ = reply.send(self.execute(&action).await);
                }
                Request::Effects(action, reply) => {
                    let effects = self.effects(&action).await;
                    if let Ok(e) = &effects {
                        self.last_effects = Some((action, e.clone()));
                    }
                    let _ = reply.send(effects);
                }
                Request::Script(expression, reply) => {
                    let mut params = EvaluateParams::new(expression);
                    params.return_by_value = Some(true);
                    params.await_promise = Some(true);
                    let reply_to =
                        self.page_call("Runtime.evaluate", self.tab().page.execute(params));
                    let _ = reply.send(match reply_to.await {
                        Ok(r) => match r.result.exception_details {
                            Some(ex) => Err(script_error("a page script", &ex)),
                            None => Ok(r.result.result.value.clone().unwrap_or_default()),
                        },
                        Err(e) => Err(e),
                    });
                }
                Request::Close(reply) => {
                    let _ = reply.send(self.close().await);
                    return;
                }
            }
        }
        // Every handle was dropped without close(): still shut Chromium down.
        let _ = self.close().await;
    }

    async fn call<T>(
        &self,
        what: &str,
        call: impl Future<Output = Result<T, CdpError>>,
    ) -> Result<T, BrowserError> {
        within(&self.alive, what, self.options.call_timeout, call).await
    }

    /// A call the tab's renderer must answer, which an open dialog holds.
    async fn page_call<T>(
        &self,
        what: &str,
        call: impl Future<Output = Result<T, CdpError>>,
    ) -> Result<T, BrowserError> {
        dialog::unblocked(&self.tab().dialogs, self.call(what, call)).await
    }

    fn tab(&self) -> &TabState {
        // Invariant: `tabs` is never empty after `open_first_tab`, and
        // `active` is kept in range by every change to `tabs`.
        &self.tabs[self.active]
    }

    async fn close(&mut self) -> Result<(), BrowserError> {
        if self.attached {
            // Not ours to close: leave the user's browser running.
            return Ok(());
        }
        if self.alive.load(Ordering::SeqCst) {
            let _ = within(
                &self.alive,
                "Browser.close",
                self.options.call_timeout,
                self.chromium.close(),
            )
            .await;
        }
        // Waits up to the call timeout for Chromium to exit by itself, then
        // ends what is left of its process tree and removes the profile.
        if let Some(owned) = self.owned.take() {
            owned.shut_down(self.options.call_timeout).await;
        }
        Ok(())
    }
}
