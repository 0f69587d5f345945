//! The actor's tabs: opening them, adopting the ones the page opens, and
//! keeping the active one in front.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use chromiumoxide::cdp::browser_protocol::target::{
    CloseTargetParams, GetTargetsParams, TargetInfo,
};
use chromiumoxide::page::Page;

use super::{Actor, TabState, within};
use crate::browser::BrowserError;
use crate::browser::dialog::{self, DialogWatch};
use crate::browser::network::{NetTracker, local_only_patterns, track_network};
use crate::domain::{Observation, Tab};

impl Actor {
    async fn new_tab_state(&self, page: Page) -> Result<TabState, BrowserError> {
        let net = Arc::new(NetTracker::default());
        self.call("Network events", track_network(&page, net.clone()))
            .await?;
        let dialogs = Arc::new(DialogWatch::default());
        self.call(
            "dialog events",
            dialog::watch_dialogs(&page, dialogs.clone()),
        )
        .await?;
        if self.options.local_only {
            // Fails remote requests in the renderer at once; resolver rules
            // alone still cost Chromium about a second per blocking script.
            self.call(
                "Network.setBlockedURLs",
                page.execute(local_only_patterns()),
            )
            .await?;
        }
        self.call(
            "Page.addScriptToEvaluateOnNewDocument",
            crate::browser::init_script::install(&page, &self.options.init_scripts),
        )
        .await?;
        Ok(TabState {
            target: page.target_id().clone(),
            page,
            net,
            dialogs,
            world: None,
            known: None,
        })
    }

    /// Opens the run's own tab. In a browser we launched, the blank tab
    /// Chromium starts with is closed so it cannot be mistaken for a tab the
    /// page opened; in an attached browser the user's tabs are left alone.
    pub(super) async fn open_first_tab(&mut self) -> Result<(), BrowserError> {
        let tab = self.blank_tab().await?;
        let ours = tab.target.clone();
        self.tabs.push(tab);
        self.active = 0;
        self.activate().await?;
        if let Some(state) = self.options.storage_state.clone() {
            let page = self.tab().page.clone();
            self.call(
                "the storage state",
                crate::browser::storage::install(&page, &state),
            )
            .await?;
        }
        if !self.attached {
            let targets = self.targets().await?;
            for t in targets
                .into_iter()
                .filter(|t| t.r#type == "page" && t.target_id != ours)
            {
                let _ = self
                    .call(
                        "Target.closeTarget",
                        self.chromium.execute(CloseTargetParams::new(t.target_id)),
                    )
                    .await;
            }
        }
        Ok(())
    }

    /// Every target of the browser (tabs, frames, workers), in one call.
    pub(super) async fn targets(&self) -> Result<Vec<TargetInfo>, BrowserError> {
        Ok(self
            .call(
                "Target.getTargets",
                self.chromium.execute(GetTargetsParams::default()),
            )
            .await?
            .result
            .target_infos)
    }

    pub(super) async fn blank_tab(&self) -> Result<TabState, BrowserError> {
        let page = self
            .call("Target.createTarget", self.chromium.new_page("about:blank"))
            .await?;
        self.new_tab_state(page).await
    }

    /// A tab the page opened is handed to us before its DevTools session
    /// answers ("Session with given id not found"); give it a moment.
    async fn wait_until_attached(&self, page: &Page) {
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            let probe = within(
                &self.alive,
                "a new tab",
                Duration::from_millis(500),
                page.evaluate_expression("1"),
            )
            .await;
            if probe.is_ok() || matches!(probe, Err(BrowserError::Closed)) {
                return;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// Brings the active tab to the front: a background tab in headless
    /// Chromium paints no frames, so a screenshot of it would never come.
    pub(super) async fn activate(&self) -> Result<(), BrowserError> {
        let page = &self.tab().page;
        self.call("Page.bringToFront", page.bring_to_front())
            .await?;
        Ok(())
    }

    /// Tabs in the order they were opened, with titles from one Target call.
    pub(super) async fn tab_list(
        &self,
        active_obs: &Observation,
    ) -> Result<Vec<Tab>, BrowserError> {
        let targets = self.targets().await?;
        Ok(self
            .tabs
            .iter()
            .enumerate()
            .map(|(index, tab)| {
                if index == self.active {
                    return Tab {
                        index,
                        url: active_obs.url.clone(),
                        title: active_obs.title.clone(),
                        active: true,
                    };
                }
                let info = targets.iter().find(|t| t.target_id == tab.target);
                Tab {
                    index,
                    url: info.map(|t| t.url.clone()).unwrap_or_default(),
                    title: info.map(|t| t.title.clone()).unwrap_or_default(),
                    active: false,
                }
            })
            .collect())
    }

    /// Brings `tabs` in line with the browser's page targets: tabs the page
    /// opened (a `target=_blank` link, `window.open`) are appended and become
    /// active, as a person's browser would show them; closed ones go away.
    pub(super) async fn sync_tabs(&mut self) -> Result<bool, BrowserError> {
        let targets = self.targets().await?;
        let pages: Vec<_> = targets.into_iter().filter(|t| t.r#type == "page").collect();
        let before = self.tabs.len();
        let active_target = self.tab().target.clone();
        self.tabs
            .retain(|tab| pages.iter().any(|t| t.target_id == tab.target));
        let mut opened = false;
        for info in pages {
            if self.tabs.iter().any(|t| t.target == info.target_id)
                || self.closed.contains(&info.target_id)
            {
                continue;
            }
            // With --cdp, only tabs opened from ours belong to this run.
            if self.attached && info.opener_id.is_none() {
                continue;
            }
            let page = match self
                .call(
                    "Target.attach",
                    self.chromium.get_page(info.target_id.clone()),
                )
                .await
            {
                Ok(p) => p,
                // Not attached yet by chromiumoxide: pick it up next time.
                Err(BrowserError::Protocol { .. }) => continue,
                Err(e) => return Err(e),
            };
            self.wait_until_attached(&page).await;
            let tab = match self.new_tab_state(page).await {
                Ok(tab) => tab,
                // The tab closed itself between listing and attaching
                // (chromiumoxide drops a gone target's channel).
                Err(BrowserError::Closed) if self.alive.load(Ordering::SeqCst) => continue,
                Err(e) => return Err(e),
            };
            self.tabs.push(tab);
            opened = true;
        }
        if self.tabs.is_empty() {
            let tab = self.blank_tab().await?;
            self.tabs.push(tab);
        }
        let active = if opened {
            self.tabs.len() - 1
        } else {
            self.tabs
                .iter()
                .position(|t| t.target == active_target)
                .unwrap_or(self.tabs.len() - 1)
        };
        let switched = self.tabs[active].target != active_target;
        self.active = active;
        if switched {
            self.activate().await?;
        }
        Ok(opened || self.tabs.len() != before)
    }
}
