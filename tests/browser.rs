//! The Chromium adapter against real pages on a loopback server: every kind
//! of action, and the bad inputs, with the page state asserted after each.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use std::time::{Duration, Instant};

use common::{find, fixture_server, has_text, launch, observe};
use dreamscope::browser::{
    Browser, BrowserError, BrowserOptions, CdpBrowser, ObserveOptions, Settle,
};
use dreamscope::domain::{Action, ElementId, ScrollDirection};

fn click(id: ElementId) -> Action {
    Action::Click { id }
}

#[tokio::test]
async fn form_controls_say_how_their_form_submits() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/post.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let method = |role: &str, name: &str| {
        obs.element(find(&obs, role, name))
            .unwrap()
            .form_method
            .clone()
    };
    assert_eq!(
        method("button", "Comment").as_deref(),
        Some("post"),
        "upper case too"
    );
    assert_eq!(method("textbox", "Comment text").as_deref(), Some("post"));
    assert_eq!(
        method("button", "Preview").as_deref(),
        Some("get"),
        "formmethod wins"
    );
    assert_eq!(
        method("textbox", "Search").as_deref(),
        Some("get"),
        "the default"
    );
    assert_eq!(method("link", "Elsewhere"), None);
    browser.close().await.unwrap();
}

#[tokio::test]
async fn observation_lists_controls_with_their_state() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let (obs, timing) = browser
        .observe(ObserveOptions::with_screenshot())
        .await
        .unwrap();

    assert_eq!(obs.title, "Form fixture");
    assert_eq!(obs.tabs.len(), 1);
    assert!(obs.tabs[0].active);
    let q = obs.element(find(&obs, "textbox", "Query")).unwrap();
    assert_eq!(q.value.as_deref(), Some("old text"));
    let pw = obs.elements.iter().find(|e| e.is_password()).unwrap();
    assert_eq!(
        pw.value.as_deref(),
        Some("********"),
        "a password is never read out"
    );
    let size = obs.element(find(&obs, "combobox", "Size")).unwrap();
    assert_eq!(size.options, vec!["Small", "Medium", "Large"]);
    assert_eq!(size.value.as_deref(), Some("Medium"));
    let gift = obs.element(find(&obs, "checkbox", "Gift wrap")).unwrap();
    assert_eq!(gift.checked, Some(false));
    assert!(
        obs.element(find(&obs, "button", "Disabled thing"))
            .unwrap()
            .disabled
    );
    // The honest rough edges: an icon-only button and a div acting as one.
    find(&obs, "button", "Cart");
    find(&obs, "clickable", "Div button");
    let link = obs.element(find(&obs, "link", "next page")).unwrap();
    assert!(
        link.href
            .as_deref()
            .unwrap()
            .ends_with("/fixtures/next.html")
    );
    assert!(has_text(&obs, "Free shipping on orders over $50."));
    // The hover menu's items are hidden until hovered.
    assert!(!has_text(&obs, "Shoes"));
    // Ids are sequential from 0.
    let ids: Vec<u32> = obs.ids().map(|i| i.0).collect();
    assert_eq!(ids, (0..ids.len() as u32).collect::<Vec<_>>());
    let shot = obs.screenshot.expect("screenshot");
    assert!(shot.png.starts_with(b"\x89PNG"), "a PNG");
    assert!(timing.total >= timing.extract);
    browser.close().await.unwrap();
}

#[tokio::test]
async fn clicking_a_link_navigates_and_settles() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let done = browser
        .execute(&click(find(&obs, "link", "next page")))
        .await
        .unwrap();
    assert!(done.navigated);
    assert_eq!(done.settle, Settle::Quiet);
    assert!(done.url.ends_with("/fixtures/next.html"));
    let obs = observe(&browser).await;
    assert_eq!(obs.title, "Next page");
    assert!(has_text(&obs, "The next page"));
    browser.close().await.unwrap();
}

#[tokio::test]
async fn typing_replaces_the_value_and_enter_submits() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let q = find(&obs, "textbox", "Query");

    // Without Enter: the value is replaced and the page stays.
    let done = browser
        .execute(&Action::Type {
            id: q,
            text: "red shoes".into(),
            enter: false,
        })
        .await
        .unwrap();
    assert!(!done.navigated);
    let obs = observe(&browser).await;
    let field = obs.element(find(&obs, "textbox", "Query")).unwrap();
    assert_eq!(
        field.value.as_deref(),
        Some("red shoes"),
        "old text replaced, not appended"
    );
    assert!(field.focused);

    // With Enter: the form is submitted.
    let done = browser
        .execute(&Action::Type {
            id: field.id.unwrap(),
            text: "blue hat".into(),
            enter: true,
        })
        .await
        .unwrap();
    assert!(done.navigated);
    let obs = observe(&browser).await;
    assert!(has_text(&obs, "Results for blue hat"), "{obs}");
    assert!(
        has_text(&obs, "size = m"),
        "the select's value was submitted too"
    );
    browser.close().await.unwrap();
}

#[tokio::test]
async fn typing_into_a_contenteditable_and_clearing_a_field() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let notes = find(&obs, "textbox", "Notes");
    browser
        .execute(&Action::Type {
            id: notes,
            text: "final".into(),
            enter: false,
        })
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert_eq!(
        obs.element(find(&obs, "textbox", "Notes"))
            .unwrap()
            .value
            .as_deref(),
        Some("final")
    );

    let q = find(&obs, "textbox", "Query");
    browser
        .execute(&Action::Type {
            id: q,
            text: String::new(),
            enter: false,
        })
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert_eq!(
        obs.element(find(&obs, "textbox", "Query")).unwrap().value,
        None,
        "emptied"
    );
    browser.close().await.unwrap();
}

#[tokio::test]
async fn select_chooses_by_label_and_fires_change() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let size = find(&obs, "combobox", "Size");
    browser
        .execute(&Action::Select {
            id: size,
            option: "large".into(),
        })
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert_eq!(
        obs.element(find(&obs, "combobox", "Size"))
            .unwrap()
            .value
            .as_deref(),
        Some("Large")
    );
    assert!(
        has_text(&obs, "Size changed to l"),
        "the page's change listener ran"
    );

    let err = browser
        .execute(&Action::Select {
            id: find(&obs, "combobox", "Size"),
            option: "Huge".into(),
        })
        .await
        .unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("no option `Huge`") && msg.contains("`Medium`"),
        "{msg}"
    );

    let err = browser
        .execute(&Action::Select {
            id: find(&obs, "textbox", "Query"),
            option: "x".into(),
        })
        .await
        .unwrap_err();
    assert!(err.to_string().contains("not a select"), "{err}");
    browser.close().await.unwrap();
}

#[tokio::test]
async fn clicks_toggle_checkboxes_and_reach_rough_edged_controls() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    browser
        .execute(&click(find(&obs, "checkbox", "Gift wrap")))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    browser
        .execute(&click(find(&obs, "radio", "Fast")))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    browser
        .execute(&click(find(&obs, "clickable", "Div button")))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert_eq!(
        obs.element(find(&obs, "checkbox", "Gift wrap"))
            .unwrap()
            .checked,
        Some(true)
    );
    assert_eq!(
        obs.element(find(&obs, "radio", "Fast")).unwrap().checked,
        Some(true)
    );
    assert!(has_text(&obs, "Div clicked"));
    browser
        .execute(&click(find(&obs, "button", "Cart")))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert!(has_text(&obs, "Cart clicked"));

    let err = browser
        .execute(&click(find(&obs, "button", "Disabled thing")))
        .await
        .unwrap_err();
    assert!(err.to_string().contains("disabled"), "{err}");
    browser.close().await.unwrap();
}

#[tokio::test]
async fn hovering_opens_a_menu_whose_items_can_be_clicked() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert!(!has_text(&obs, "Shoes"), "the menu starts shut");
    browser
        .execute(&Action::Hover {
            id: find(&obs, "button", "Categories"),
        })
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let shoes = find(&obs, "link", "Shoes");
    find(&obs, "link", "Hats");
    let done = browser.execute(&click(shoes)).await.unwrap();
    assert!(done.url.ends_with("?c=shoes"), "{}", done.url);
    browser.close().await.unwrap();
}

#[tokio::test]
async fn a_link_that_opens_a_tab_is_followed_and_tabs_can_be_managed() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let done = browser
        .execute(&click(find(&obs, "link", "Open in new tab")))
        .await
        .unwrap();
    assert!(
        done.url.contains("tab=new"),
        "the new tab is the active one: {}",
        done.url
    );
    let obs = observe(&browser).await;
    assert_eq!(obs.tabs.len(), 2);
    assert!(obs.tabs[1].active);
    assert!(has_text(&obs, "Query: ?tab=new"));
    assert_eq!(obs.tabs[0].title, "Form fixture");

    browser
        .execute(&Action::TabFocus { index: 0 })
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert_eq!(obs.title, "Form fixture");
    assert!(obs.tabs[0].active);

    let err = browser
        .execute(&Action::TabFocus { index: 5 })
        .await
        .unwrap_err();
    assert!(
        matches!(err, BrowserError::NoSuchTab { index: 5, count: 2 }),
        "{err}"
    );

    browser.execute(&Action::CloseTab).await.unwrap();
    let obs = observe(&browser).await;
    assert_eq!(obs.tabs.len(), 1);
    assert_eq!(obs.title, "Next page");

    browser.execute(&Action::NewTab).await.unwrap();
    let obs = observe(&browser).await;
    assert_eq!(obs.tabs.len(), 2);
    assert_eq!(obs.url, "about:blank");
    browser.execute(&Action::CloseTab).await.unwrap();
    browser.execute(&Action::CloseTab).await.unwrap();
    let obs = observe(&browser).await;
    assert_eq!(obs.tabs.len(), 1, "closing the last tab leaves a blank one");
    browser.close().await.unwrap();
}

#[tokio::test]
async fn goto_back_and_forward_walk_the_history() {
    let server = fixture_server().await;
    let browser = launch().await;
    let err = browser.execute(&Action::GoBack).await.unwrap_err();
    assert!(err.to_string().contains("no earlier page"), "{err}");
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    browser
        .goto(&server.url("/fixtures/next.html"))
        .await
        .unwrap();
    let back = browser.execute(&Action::GoBack).await.unwrap();
    assert!(back.url.ends_with("/fixtures/form.html"), "{}", back.url);
    assert!(back.navigated);
    let fwd = browser.execute(&Action::GoForward).await.unwrap();
    assert!(fwd.url.ends_with("/fixtures/next.html"));
    let err = browser.execute(&Action::GoForward).await.unwrap_err();
    assert!(err.to_string().contains("no later page"), "{err}");
    browser.close().await.unwrap();
}

#[tokio::test]
async fn scrolling_moves_the_viewport_and_changes_what_is_observed() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/long.html"))
        .await
        .unwrap();
    let top = observe(&browser).await;
    assert_eq!(top.scroll.y, 0.0);
    assert!(has_text(&top, "Top of the long page"));
    assert!(
        !has_text(&top, "Bottom button"),
        "only the viewport is observed"
    );
    for _ in 0..6 {
        browser
            .execute(&Action::Scroll {
                direction: ScrollDirection::Down,
            })
            .await
            .unwrap();
    }
    let bottom = observe(&browser).await;
    assert!(bottom.scroll.y > 2000.0, "{:?}", bottom.scroll);
    find(&bottom, "button", "Bottom button");
    assert!(!has_text(&bottom, "Top of the long page"));
    browser
        .execute(&Action::Scroll {
            direction: ScrollDirection::Up,
        })
        .await
        .unwrap();
    let up = observe(&browser).await;
    assert!(up.scroll.y < bottom.scroll.y);
    browser.close().await.unwrap();
}

#[tokio::test]
async fn pressing_keys_reaches_the_focused_element() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let q = find(&obs, "textbox", "Query");
    browser
        .execute(&Action::Type {
            id: q,
            text: "abc".into(),
            enter: false,
        })
        .await
        .unwrap();
    browser
        .execute(&Action::Press {
            keys: "Backspace".into(),
        })
        .await
        .unwrap();
    browser
        .execute(&Action::Press {
            keys: "Shift+d".into(),
        })
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert_eq!(
        obs.element(find(&obs, "textbox", "Query"))
            .unwrap()
            .value
            .as_deref(),
        Some("abD")
    );
    browser
        .execute(&Action::Press {
            keys: "Control+a".into(),
        })
        .await
        .unwrap();
    browser
        .execute(&Action::Press {
            keys: "Delete".into(),
        })
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert_eq!(
        obs.element(find(&obs, "textbox", "Query")).unwrap().value,
        None,
        "select-all then delete"
    );
    browser
        .execute(&Action::Press { keys: "Tab".into() })
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert!(
        obs.elements
            .iter()
            .find(|e| e.focused)
            .unwrap()
            .is_password(),
        "Tab moved focus on"
    );
    let done = browser
        .execute(&Action::Press {
            keys: "Enter".into(),
        })
        .await
        .unwrap();
    assert!(done.navigated, "Enter in a field submits its form");
    browser.close().await.unwrap();
}

#[tokio::test]
async fn execution_waits_for_the_network_to_be_quiet() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let done = browser
        .execute(&click(find(&obs, "button", "Load more")))
        .await
        .unwrap();
    assert_eq!(done.settle, Settle::Quiet);
    assert!(
        done.settle_ms >= 500,
        "waited for the 600 ms fetch: {}",
        done.settle_ms
    );
    let obs = observe(&browser).await;
    assert!(
        has_text(&obs, "Loaded: done"),
        "the fetch's result is on the page"
    );
    browser.close().await.unwrap();
}

#[tokio::test]
async fn frames_and_shadow_roots_are_observed_and_clickable() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/frames.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let inner = find(&obs, "button", "Inner button");
    let bbox = obs.element(inner).unwrap().bbox;
    assert!(
        bbox.y > 50.0,
        "iframe elements are placed in page coordinates: {bbox:?}"
    );
    browser.execute(&click(inner)).await.unwrap();
    let obs = observe(&browser).await;
    let shadow = find(&obs, "button", "Shadow button");
    browser.execute(&click(shadow)).await.unwrap();
    let obs = observe(&browser).await;
    assert!(has_text(&obs, "Inner clicked"), "{obs}");
    assert!(has_text(&obs, "Shadow clicked"), "{obs}");
    browser.close().await.unwrap();
}

#[tokio::test]
async fn set_of_mark_labels_the_screenshot_and_leaves_the_page_alone() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let (obs, _) = browser
        .observe(ObserveOptions {
            screenshot: true,
            som: true,
        })
        .await
        .unwrap();
    let plain = obs.screenshot.unwrap();
    let som = obs.som_screenshot.unwrap();
    assert!(som.png.starts_with(b"\x89PNG"));
    assert_ne!(plain.png, som.png, "the boxes are drawn");
    let again = observe(&browser).await;
    assert_eq!(
        again.elements.len(),
        obs.elements.len(),
        "the overlay was removed"
    );
    browser.close().await.unwrap();
}

#[tokio::test]
async fn unknown_and_stale_ids_are_errors_that_say_what_exists() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let err = browser.execute(&click(ElementId(0))).await.unwrap_err();
    assert!(matches!(err, BrowserError::NotObserved(_)), "{err}");

    let obs = observe(&browser).await;
    let n = obs.ids().count() as u32;
    let err = browser.execute(&click(ElementId(999))).await.unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("[999]") && msg.contains(&format!("0-{}", n - 1)),
        "{msg}"
    );

    // Ids of an observation die with the next action.
    browser
        .execute(&click(find(&obs, "link", "next page")))
        .await
        .unwrap();
    let err = browser
        .execute(&click(find(&obs, "link", "next page")))
        .await
        .unwrap_err();
    assert!(matches!(err, BrowserError::NotObserved(_)), "{err}");
    browser.close().await.unwrap();
}

#[tokio::test]
async fn bad_and_unreachable_urls_are_clear_errors() {
    let browser = launch().await;
    let err = browser.goto("http://").await.unwrap_err();
    assert!(matches!(err, BrowserError::BadUrl { .. }), "{err}");
    let err = browser.goto("ftp://example.test/").await.unwrap_err();
    assert!(err.to_string().contains("not supported"), "{err}");
    // A port nothing listens on.
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let err = browser
        .goto(&format!("http://127.0.0.1:{port}/"))
        .await
        .unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("ERR_CONNECTION_REFUSED") && msg.contains("server running"),
        "{msg}"
    );
    // The browser is still usable afterwards.
    browser.goto("about:blank").await.unwrap();
    browser.close().await.unwrap();
}

#[tokio::test]
async fn a_page_that_never_finishes_loading_is_bounded_in_time() {
    let server = fixture_server().await;
    let options = BrowserOptions {
        navigation_timeout: Duration::from_secs(2),
        ..common::test_options()
    };
    let browser = CdpBrowser::launch(&options).await.unwrap();
    let started = Instant::now();
    let done = browser.goto(&server.url("/never")).await.unwrap();
    assert_eq!(done.settle, Settle::Deadline);
    assert!(
        started.elapsed() < Duration::from_secs(6),
        "{:?}",
        started.elapsed()
    );
    let obs = observe(&browser).await;
    assert!(
        has_text(&obs, "Partial content"),
        "what arrived is observed: {obs}"
    );

    let started = Instant::now();
    let err = browser.goto(&server.url("/hang")).await.unwrap_err();
    assert!(started.elapsed() < Duration::from_secs(6));
    assert!(err.to_string().contains("no response within 2s"), "{err}");
    // And the browser still works.
    browser
        .goto(&server.url("/fixtures/next.html"))
        .await
        .unwrap();
    browser.close().await.unwrap();
}

#[tokio::test]
async fn a_killed_browser_is_an_error_not_a_hang() {
    let browser = launch().await;
    browser.goto("about:blank").await.unwrap();
    let pid = browser.process_id().expect("launched browsers have a pid");
    let status = std::process::Command::new("kill")
        .arg("-9")
        .arg(pid.to_string())
        .status()
        .unwrap();
    assert!(status.success());
    let started = Instant::now();
    let mut last = None;
    // The dead connection is noticed within a call or two.
    for _ in 0..3 {
        match browser.observe(ObserveOptions::default()).await {
            Err(e) => {
                last = Some(e);
                if matches!(last, Some(BrowserError::Closed)) {
                    break;
                }
            }
            Ok(_) => tokio::time::sleep(Duration::from_millis(200)).await,
        }
    }
    assert!(matches!(last, Some(BrowserError::Closed)), "{last:?}");
    assert!(
        started.elapsed() < Duration::from_secs(25),
        "{:?}",
        started.elapsed()
    );
    browser.close().await.unwrap();
}

#[tokio::test]
async fn stop_does_nothing_to_the_page() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/next.html"))
        .await
        .unwrap();
    let done = browser
        .execute(&Action::Stop {
            answer: "42".into(),
        })
        .await
        .unwrap();
    assert_eq!(done.settle, Settle::Immediate);
    assert!(!done.navigated);
    browser.close().await.unwrap();
}

#[tokio::test]
async fn local_only_reaches_loopback_and_nothing_else() {
    let server = fixture_server().await;
    let options = BrowserOptions {
        local_only: true,
        ..common::test_options()
    };
    let browser = CdpBrowser::launch(&options).await.unwrap();
    browser
        .goto(&server.url("/fixtures/next.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert!(has_text(&obs, "The next page"));
    let err = browser.goto("http://example.com/").await.unwrap_err();
    assert!(matches!(err, BrowserError::Navigation { .. }), "{err}");
    browser.close().await.unwrap();
}

/// A Chromium started by the test itself, as a user would for `--cdp`.
/// Dropping it ends it, so a failing test leaks no browser.
struct ExternalChromium {
    child: std::process::Child,
    /// The `ws://` address from its "DevTools listening on" line.
    ws: String,
    /// `http://127.0.0.1:PORT`, the same browser's HTTP DevTools address.
    http: String,
    _profile: tempfile::TempDir,
}

impl ExternalChromium {
    fn start() -> ExternalChromium {
        use std::io::BufRead as _;
        let path = dreamscope::browser::find_chromium().expect("Chromium is installed");
        let profile = tempfile::tempdir().unwrap();
        let mut command = std::process::Command::new(path);
        command
            .arg("--headless=new")
            // Port 0: Chromium picks a free one and prints it.
            .arg("--remote-debugging-port=0")
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .args(dreamscope::browser::launch::CHROMIUM_ARGS)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped());
        if running_as_root() {
            command.arg("--no-sandbox");
        }
        let mut child = command.arg("about:blank").spawn().unwrap();
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        // Keeps reading after the address line: a full pipe would block Chromium.
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr)
                .lines()
                .map_while(Result::ok)
            {
                if let Some(at) = line.find("ws://") {
                    let _ = tx.send(line[at..].trim().to_string());
                }
            }
        });
        let mut external = ExternalChromium {
            child,
            ws: String::new(),
            http: String::new(),
            _profile: profile,
        };
        // On timeout the guard, already built, ends the browser.
        external.ws = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("Chromium prints its DevTools address");
        let port = url::Url::parse(&external.ws)
            .unwrap()
            .port()
            .expect("the address has a port");
        external.http = format!("http://127.0.0.1:{port}");
        external
    }

    /// The browser's own answer to /json/version: it is up and serving DevTools.
    /// A bare HTTP request, not reqwest: reqwest needs the TLS provider installed,
    /// and installing it here would hide whether `--cdp http://` works without it.
    async fn version(&self) -> Result<serde_json::Value, String> {
        use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
        let ask = async {
            let address = self.http.trim_start_matches("http://");
            let mut stream = tokio::net::TcpStream::connect(address)
                .await
                .map_err(|e| e.to_string())?;
            stream
                .write_all(b"GET /json/version HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
                .await
                .map_err(|e| e.to_string())?;
            // Chromium keeps the connection open: read as far as Content-Length says.
            let mut raw = Vec::new();
            loop {
                let mut chunk = [0u8; 4096];
                let n = stream.read(&mut chunk).await.map_err(|e| e.to_string())?;
                if n == 0 {
                    return Err(format!("closed early: {:?}", String::from_utf8_lossy(&raw)));
                }
                raw.extend_from_slice(&chunk[..n]);
                let text = String::from_utf8_lossy(&raw).to_string();
                if let Some((head, body)) = text.split_once("\r\n\r\n") {
                    let length: usize = head
                        .lines()
                        .find_map(|l| {
                            l.to_ascii_lowercase()
                                .strip_prefix("content-length:")
                                .map(|v| v.trim().to_string())
                        })
                        .and_then(|v| v.parse().ok())
                        .ok_or_else(|| format!("no Content-Length in {head:?}"))?;
                    if body.len() >= length {
                        return Ok(body.to_string());
                    }
                }
            }
        };
        let body = tokio::time::timeout(Duration::from_secs(5), ask)
            .await
            .map_err(|_| "no answer within 5 s".to_string())??;
        serde_json::from_str(&body).map_err(|e| format!("{e}: {body:?}"))
    }
}

impl Drop for ExternalChromium {
    fn drop(&mut self) {
        // SIGTERM first so Chromium ends its helper processes itself.
        let _ = std::process::Command::new("kill")
            .arg(self.child.id().to_string())
            .status();
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn running_as_root() -> bool {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata("/proc/self")
        .map(|m| m.uid() == 0)
        .unwrap_or(false)
}

/// For an `http://` address chromiumoxide asks the browser's /json/version with its own
/// reqwest client, which panics unless a TLS provider is installed, so attaching must
/// install one itself. That shows only in a process where nothing installed one before,
/// and other tests of this binary do: the attaching test runs in a process of its own,
/// this test binary started again with that test alone.
#[test]
fn attaching_with_cdp_works_in_a_process_where_no_tls_provider_was_installed() {
    const TEST: &str = "attaching_with_cdp_drives_a_running_browser_and_closing_only_detaches";
    // libtest names a test by its module path without the crate's name.
    let name = match module_path!().split_once("::") {
        Some((_, module)) => format!("{module}::{TEST}"),
        None => TEST.to_string(),
    };
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", &name, "--ignored", "--test-threads=1"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("1 passed"),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[tokio::test]
#[ignore = "runs alone in a process of its own: attaching_with_cdp_works_in_a_process_where_no_tls_provider_was_installed"]
async fn attaching_with_cdp_drives_a_running_browser_and_closing_only_detaches() {
    assert!(
        rustls::crypto::CryptoProvider::get_default().is_none(),
        "a TLS provider is installed already, so this cannot show that attaching installs one: \
         run this test alone in its process"
    );
    let server = fixture_server().await;
    let external = ExternalChromium::start();
    let up = external.version().await;
    assert!(up.is_ok(), "the external browser is up: {up:?}");

    let options = BrowserOptions {
        cdp_url: Some(external.ws.clone()),
        ..common::test_options()
    };
    let browser = CdpBrowser::launch(&options).await.unwrap();
    assert_eq!(
        browser.process_id(),
        None,
        "an attached browser is not ours"
    );
    browser
        .goto(&server.url("/fixtures/form.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let done = browser
        .execute(&Action::Type {
            id: find(&obs, "textbox", "Query"),
            text: "attached".into(),
            enter: true,
        })
        .await
        .unwrap();
    assert!(done.navigated);
    let obs = observe(&browser).await;
    assert!(has_text(&obs, "Results for attached"), "{obs}");
    browser.close().await.unwrap();

    // Closing detached and left the user's browser running.
    let version = external.version().await;
    assert!(version.is_ok(), "{version:?}");
    assert!(version.unwrap()["webSocketDebuggerUrl"].is_string());

    // The http:// form of the address attaches to the same browser.
    let options = BrowserOptions {
        cdp_url: Some(external.http.clone()),
        ..common::test_options()
    };
    let browser = CdpBrowser::launch(&options).await.unwrap();
    browser
        .goto(&server.url("/fixtures/next.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    assert!(has_text(&obs, "The next page"), "{obs}");
    browser.close().await.unwrap();
    assert!(external.version().await.is_ok());
}

/// Sends a signal to a process (SIGSTOP freezes it, SIGCONT thaws it).
fn signal(pid: u32, name: &str) {
    let status = std::process::Command::new("kill")
        .arg(format!("-{name}"))
        .arg(pid.to_string())
        .status()
        .unwrap();
    assert!(status.success(), "kill -{name} {pid}");
}

/// Thaws the frozen browser even when the test fails, so it can be closed.
struct Thaw(u32);

impl Drop for Thaw {
    fn drop(&mut self) {
        let _ = std::process::Command::new("kill")
            .args(["-CONT", &self.0.to_string()])
            .status();
    }
}

#[tokio::test]
async fn the_first_goto_in_a_frozen_browser_is_a_timeout_not_a_hang() {
    let server = fixture_server().await;
    let options = BrowserOptions {
        call_timeout: Duration::from_secs(3),
        ..common::test_options()
    };
    let browser = CdpBrowser::launch(&options).await.unwrap();
    let pid = browser.process_id().expect("launched browsers have a pid");
    // Alive but frozen: its DevTools port still accepts TCP (the kernel
    // does), but nothing answers the WebSocket handshake.
    signal(pid, "STOP");
    let thaw = Thaw(pid);
    let started = Instant::now();
    let result = tokio::time::timeout(
        Duration::from_secs(30),
        browser.goto(&server.url("/fixtures/next.html")),
    )
    .await;
    let err = result.expect("goto returned").unwrap_err();
    match &err {
        BrowserError::Timeout { what, after } => {
            assert!(what.contains("connecting"), "{err}");
            assert_eq!(*after, Duration::from_secs(3));
        }
        other => panic!("expected a timeout, got {other:?}"),
    }
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "{:?}",
        started.elapsed()
    );

    // Thawed, the browser works again.
    drop(thaw);
    browser
        .goto(&server.url("/fixtures/next.html"))
        .await
        .unwrap();
    assert!(has_text(&observe(&browser).await, "The next page"));
    browser.close().await.unwrap();
}
