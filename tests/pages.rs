//! Observation of real-world saved pages: DOMs nobody on this project wrote.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use common::{file_url, saved_page_options, shared_pages};
use dreamscope::browser::{Browser, CdpBrowser, ObserveOptions};

#[tokio::test]
async fn every_saved_page_is_observed_with_elements() {
    let Some(pages) = shared_pages() else { return };
    let browser = CdpBrowser::launch(&saved_page_options()).await.unwrap();
    let mut failures = Vec::new();
    for page in &pages {
        let name = page.file_name().unwrap().to_string_lossy().to_string();
        // Scripts and remote resources fail offline: the page must still be observed.
        if let Err(e) = browser.goto(&file_url(page)).await {
            failures.push(format!("{name}: goto: {e}"));
            continue;
        }
        match browser.observe(ObserveOptions::with_screenshot()).await {
            Ok((obs, _)) => {
                if obs.elements.is_empty() {
                    failures.push(format!("{name}: no elements"));
                }
                if obs.ids().count() == 0 && obs.elements.iter().all(|e| e.name.is_empty()) {
                    failures.push(format!("{name}: nothing readable"));
                }
                if !obs
                    .screenshot
                    .is_some_and(|s| s.png.starts_with(b"\x89PNG"))
                {
                    failures.push(format!("{name}: no screenshot"));
                }
                // Every line of the text form is one line.
                for e in &obs.elements {
                    if e.to_string().contains('\n') {
                        failures.push(format!("{name}: multi-line element {e}"));
                        break;
                    }
                }
            }
            Err(e) => failures.push(format!("{name}: observe: {e}")),
        }
    }
    browser.close().await.unwrap();
    assert!(
        failures.is_empty(),
        "{} of {} pages failed:\n{}",
        failures.len(),
        pages.len(),
        failures.join("\n")
    );
    eprintln!("observed {} saved pages", pages.len());
}
