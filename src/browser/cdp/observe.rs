//! Observing the active tab: the extraction script's page, Set-of-Mark
//! screenshots, or the dialog that holds the page.

use std::time::Instant;

use base64::Engine as _;
use chromiumoxide::cdp::browser_protocol::page::{
    CaptureScreenshotFormat, CaptureScreenshotParams,
};

use super::Actor;
use crate::browser::extract::{self, RawObservation};
use crate::browser::{BrowserError, ObserveOptions, ObserveTiming};
use crate::domain::{ElementId, Observation, Screenshot};

impl Actor {
    /// Observes the page, or, while a dialog holds it, the dialog.
    pub(super) async fn observe(
        &mut self,
        options: ObserveOptions,
    ) -> Result<(Observation, ObserveTiming), BrowserError> {
        self.last_effects = None;
        let started = Instant::now();
        let observed = match self.observe_page(options).await {
            Err(BrowserError::DialogOpen { .. }) => None,
            other => Some(other?),
        };
        let (mut observation, timing) = match observed {
            Some(seen) => seen,
            // Closed again before it could be read (answered from elsewhere,
            // a navigation that dropped it): the page can be read once more.
            None if self.tab().dialogs.open().is_none() => self.observe_page(options).await?,
            None => (self.observe_dialog().await?, ObserveTiming::default()),
        };
        observation.dialog_notes = self.tab().dialogs.take_notes();
        let total = started.elapsed().as_millis() as u64;
        Ok((observation, ObserveTiming { total, ..timing }))
    }

    /// The observation of a tab a dialog holds: its address, title and tabs
    /// come from the browser, and the page itself (which cannot be read)
    /// has no elements.
    async fn observe_dialog(&mut self) -> Result<Observation, BrowserError> {
        let dialog = self.tab().dialogs.open();
        let targets = self.targets().await?;
        let info = targets.iter().find(|t| t.target_id == self.tab().target);
        let mut observation = Observation {
            url: info.map(|t| t.url.clone()).unwrap_or_default(),
            title: info.map(|t| t.title.clone()).unwrap_or_default(),
            dialog,
            ..Observation::default()
        };
        observation.tabs = self.tab_list(&observation).await?;
        let tab = &mut self.tabs[self.active];
        tab.world = None;
        tab.known = Some(Vec::new());
        Ok(observation)
    }

    async fn observe_page(
        &mut self,
        options: ObserveOptions,
    ) -> Result<(Observation, ObserveTiming), BrowserError> {
        let started = Instant::now();
        self.sync_tabs().await?;
        let world = self.create_world().await?;
        let json: String = self.evaluate(world, extract::EXTRACT, "extraction").await?;
        let raw = RawObservation::parse(&json).map_err(|e| BrowserError::Protocol {
            what: "extraction".into(),
            reason: format!("the script returned malformed data: {e}"),
        })?;
        let mut observation = raw.into_observation();
        let extract_ms = started.elapsed().as_millis() as u64;

        let shot_started = Instant::now();
        if options.screenshot || options.som {
            observation.screenshot = Some(self.screenshot().await?);
        }
        if options.som {
            let _: u64 = self
                .call_function(
                    world,
                    extract::SOM,
                    vec![serde_json::json!(true)],
                    "Set-of-Mark",
                )
                .await?;
            let shot = self.screenshot().await;
            let _: Result<u64, _> = self
                .call_function(
                    world,
                    extract::SOM,
                    vec![serde_json::json!(false)],
                    "Set-of-Mark",
                )
                .await;
            observation.som_screenshot = Some(shot?);
        }
        let screenshot_ms = shot_started.elapsed().as_millis() as u64;

        observation.tabs = self.tab_list(&observation).await?;
        let known: Vec<ElementId> = observation.ids().collect();
        let tab = &mut self.tabs[self.active];
        tab.world = Some(world);
        tab.known = Some(known);
        let timing = ObserveTiming {
            extract: extract_ms,
            screenshot: screenshot_ms,
            total: started.elapsed().as_millis() as u64,
        };
        Ok((observation, timing))
    }

    pub(super) async fn screenshot(&self) -> Result<Screenshot, BrowserError> {
        let params = CaptureScreenshotParams {
            format: Some(CaptureScreenshotFormat::Png),
            capture_beyond_viewport: Some(false),
            // Faster PNG encoding for somewhat larger files: a screenshot is
            // taken every step, and the time is on the critical path.
            optimize_for_speed: Some(true),
            ..Default::default()
        };
        let shot = self
            .page_call("Page.captureScreenshot", self.tab().page.execute(params))
            .await?;
        let data: &str = shot.result.data.as_ref();
        let png = base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| BrowserError::Protocol {
                what: "Page.captureScreenshot".into(),
                reason: format!("the image is not base64: {e}"),
            })?;
        Ok(Screenshot { png })
    }
}
