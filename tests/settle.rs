//! How an action's page comes to rest, in real Chromium on the sandbox's `/__lab/late` page:
//! settling waits for what the action set off (requests, timers, DOM changes, a navigation),
//! so nothing a page fetches late is lost, yet an action that sets off nothing is not held
//! back by a fixed wait, and a page that never stops changing ends at the bound.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::time::Duration;

use common::{find, has_text, launch, observe};
use dreamscope::browser::{Browser, BrowserOptions, CdpBrowser, Settle};
use dreamscope::domain::Action;
use dreamscope::sandbox::lab::{DELAYS_MS, answer_text};
use dreamscope::sandbox::{SandboxServer, Site};

async fn lab() -> (SandboxServer, CdpBrowser) {
    let server = SandboxServer::start(Site::Forum, 0)
        .await
        .expect("the site starts on a free port");
    let browser = launch().await;
    let done = browser
        .goto(&format!("{}__lab/late", server.url()))
        .await
        .expect("the lab page opens");
    assert_eq!(done.settle, Settle::Quiet);
    (server, browser)
}

async fn click(browser: &CdpBrowser, name: &str) -> dreamscope::browser::Execution {
    let obs = observe(browser).await;
    let id = find(&obs, "button", name);
    browser
        .execute(&Action::Click { id })
        .await
        .expect("the click runs")
}

#[tokio::test]
async fn answers_the_server_holds_back_are_in_the_observation_after_the_click() {
    let (server, browser) = lab().await;
    let done = click(&browser, "Fetch slow answers").await;
    assert_eq!(done.settle, Settle::Quiet);
    let obs = observe(&browser).await;
    for ms in DELAYS_MS {
        let text = format!("slow: {}", answer_text(ms));
        assert!(has_text(&obs, &text), "{text:?} is shown:\n{obs}");
    }
    assert!(
        done.settle_ms >= 1_500,
        "waited for the slowest answer: {} ms",
        done.settle_ms
    );
    browser.close().await.unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn fetches_a_click_starts_later_are_in_the_observation_after_the_click() {
    let (server, browser) = lab().await;
    let done = click(&browser, "Fetch later").await;
    assert_eq!(done.settle, Settle::Quiet);
    let obs = observe(&browser).await;
    for ms in DELAYS_MS {
        let text = format!("later {ms} ms: {}", answer_text(0));
        assert!(has_text(&obs, &text), "{text:?} is shown:\n{obs}");
    }
    browser.close().await.unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn a_click_that_sets_off_nothing_settles_quiet_without_a_fixed_wait() {
    let (server, browser) = lab().await;
    let done = click(&browser, "Nothing happens").await;
    assert_eq!(done.settle, Settle::Quiet);
    assert!(
        done.settle_ms < 300,
        "settled in the short quiet period, not a 300 ms network silence: {} ms",
        done.settle_ms
    );
    browser.close().await.unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn a_click_on_a_link_settles_quiet_on_the_loaded_page() {
    let server = SandboxServer::start(Site::Forum, 0).await.unwrap();
    let browser = launch().await;
    browser.goto(server.url()).await.unwrap();
    let obs = observe(&browser).await;
    let link = obs
        .elements
        .iter()
        .find(|e| {
            let href = e.href.as_deref().unwrap_or("#");
            e.id.is_some() && e.role == "link" && !href.contains('#') && href.contains("/post/")
        })
        .expect("the home page has links");
    let (id, name) = (link.id.unwrap(), link.name.clone());
    let done = browser.execute(&Action::Click { id }).await.unwrap();
    assert!(done.navigated, "{name:?} leads elsewhere");
    assert_eq!(done.settle, Settle::Quiet);
    let after = observe(&browser).await;
    assert_eq!(after.url, done.url, "the observation is of the new page");
    browser.close().await.unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn a_page_that_never_stops_changing_ends_at_the_deadline_within_the_bound() {
    let server = SandboxServer::start(Site::Forum, 0).await.unwrap();
    let bound = Duration::from_millis(1_500);
    let browser = CdpBrowser::launch(&BrowserOptions {
        settle_timeout: bound,
        ..common::test_options()
    })
    .await
    .unwrap();
    browser
        .goto(&format!("{}__lab/late", server.url()))
        .await
        .unwrap();
    let done = click(&browser, "Keep changing").await;
    assert_eq!(done.settle, Settle::Deadline);
    let ms = done.settle_ms;
    assert!(
        (1_500..2_500).contains(&ms),
        "ended at the 1.5 s bound, not before nor long after: {ms} ms"
    );
    browser.close().await.unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn a_frame_dropped_while_it_loads_does_not_hold_the_page() {
    let (server, browser) = lab().await;
    let done = click(&browser, "Drop a loading frame").await;
    assert_eq!(done.settle, Settle::Quiet, "{done:?}");
    // The frame never reports that it stopped loading; it was removed.
    let done = click(&browser, "Nothing happens").await;
    assert_eq!(done.settle, Settle::Quiet, "{done:?}");
    assert!(done.settle_ms < 1_000, "{} ms", done.settle_ms);
    browser.close().await.unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn a_frame_that_keeps_loading_is_waited_for_until_it_stalls_and_not_by_later_actions() {
    let (server, browser) = lab().await;
    let done = click(&browser, "Open a slow frame").await;
    assert_eq!(done.settle, Settle::Quiet, "{done:?}");
    assert!(
        (1_500..4_500).contains(&done.settle_ms),
        "the frame the click opened is waited for until it counts as stalled: {} ms",
        done.settle_ms
    );
    // Still loading, but not this action's doing (an ad frame on a real site).
    let done = click(&browser, "Nothing happens").await;
    assert_eq!(done.settle, Settle::Quiet, "{done:?}");
    assert!(done.settle_ms < 1_000, "{} ms", done.settle_ms);
    browser.close().await.unwrap();
    server.shutdown().await;
}
