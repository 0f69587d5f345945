//! Pages that open the browser's own dialogs, on every site under
//! `/__lab/dialogs/` (like `/__lab/late`, not part of what an agent is asked
//! to do). What the page learns from each answer reaches the server, and
//! `/__state` shows it under `dialog_lab`:
//! - `/__lab/dialogs/alert`: calls `alert()` while it loads, then says so.
//! - `/__lab/dialogs/listing`: a listing whose "Take down" button asks
//!   `confirm("Delete this listing? ...")`; accepting deletes it
//!   (`listing: "deleted"`), dismissing keeps it and is counted.
//! - `/__lab/dialogs/prompt`: "Rename" asks `prompt()` for the saved
//!   search's new name (offering the current one); the answer is the new name.
//! - `/__lab/dialogs/draft`: a message form that asks before the page is
//!   left (`beforeunload`) once its text was changed.
//! - `/__lab/dialogs/chained`: "Save" calls `alert()` then `confirm()` at
//!   once, so the alert's closing and the confirm's opening race.
//! - `/__lab/dialogs/late`: "Delete" asks its confirm from a timer, after
//!   the click has settled.

use std::sync::{Arc, Mutex};

use crate::lock::lock;

use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::Html;
use axum::routing::get;
use serde::Serialize;

use super::web::SiteApp;

/// The name the saved search starts with.
pub const SAVED_SEARCH: &str = "Bikes under $200";

/// What the dialog pages were told, since the last `/__reset`.
#[derive(Debug, Default)]
pub struct DialogLab {
    state: Mutex<LabState>,
}

#[derive(Debug, Clone, Serialize)]
pub struct LabState {
    /// `listed` or `deleted`.
    pub listing: &'static str,
    /// How often the delete question was answered with Cancel.
    pub kept: u32,
    pub saved_search: String,
}

impl Default for LabState {
    fn default() -> Self {
        LabState {
            listing: "listed",
            kept: 0,
            saved_search: SAVED_SEARCH.into(),
        }
    }
}

impl DialogLab {
    fn update(&self, f: impl FnOnce(&mut LabState)) {
        f(&mut lock(&self.state));
    }

    pub fn snapshot(&self) -> serde_json::Value {
        let state = lock(&self.state);
        serde_json::to_value(&*state).unwrap_or_default()
    }

    pub fn reset(&self) {
        self.update(|s| *s = LabState::default());
    }
}

pub fn routes<A: SiteApp>() -> Router<Arc<A>> {
    Router::new()
        .route("/__lab/dialogs/alert", get(alert_page))
        .route(
            "/__lab/dialogs/listing",
            get(listing_page::<A>).post(answered::<A>),
        )
        .route(
            "/__lab/dialogs/prompt",
            get(prompt_page::<A>).post(renamed::<A>),
        )
        .route("/__lab/dialogs/draft", get(draft_page))
        .route("/__lab/dialogs/chained", get(chained_page))
        .route("/__lab/dialogs/late", get(late_page))
}

/// What the delete question's answer was: `delete` or `keep`.
async fn answered<A: SiteApp>(State(app): State<Arc<A>>, body: String) -> StatusCode {
    match body.trim() {
        "delete" => app.core().dialogs.update(|s| s.listing = "deleted"),
        "keep" => app.core().dialogs.update(|s| s.kept += 1),
        _ => return StatusCode::BAD_REQUEST,
    }
    StatusCode::NO_CONTENT
}

async fn renamed<A: SiteApp>(State(app): State<Arc<A>>, body: String) -> StatusCode {
    app.core()
        .dialogs
        .update(|s| s.saved_search = body.trim().to_string());
    StatusCode::NO_CONTENT
}

fn page(title: &str, body: &str) -> Html<String> {
    Html(format!(
        r#"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title></head>
<body>
{body}
</body></html>"#
    ))
}

/// The text the alert on load says.
pub const ALERT_TEXT: &str = "Welcome back! Your saved search has 3 new listings.";

async fn alert_page() -> Html<String> {
    page(
        "Alert on load",
        &format!(
            r#"<h1>Alert on load</h1>
<p id="status">The alert has not been answered.</p>
<script>
alert({text:?});
document.getElementById("status").textContent = "The alert was answered.";
</script>"#,
            text = ALERT_TEXT
        ),
    )
}

/// The question behind "Take down".
pub const DELETE_QUESTION: &str = "Delete this listing? This cannot be undone.";

async fn listing_page<A: SiteApp>(State(app): State<Arc<A>>) -> Html<String> {
    let listed = app.core().dialogs.snapshot()["listing"] == "listed";
    let shown = if listed {
        r#"<article id="listing"><h2>Vintage bicycle</h2><p>$120, pick up in town.</p>
<button type="button" id="down">Take down</button></article>"#
    } else {
        r#"<p>The listing was deleted.</p>"#
    };
    page(
        "Your listing",
        &format!(
            r#"<h1>Your listing</h1>
{shown}
<p id="outcome" role="status"></p>
<script>
var down = document.getElementById("down");
if (down) down.addEventListener("click", function () {{
  var yes = confirm({question:?});
  fetch("/__lab/dialogs/listing", {{ method: "POST", body: yes ? "delete" : "keep" }})
    .then(function () {{
      document.getElementById("outcome").textContent =
        yes ? "The listing was deleted." : "Kept the listing.";
      if (yes) document.getElementById("listing").remove();
    }});
}});
</script>"#,
            question = DELETE_QUESTION
        ),
    )
}

/// The question "Rename" asks.
pub const RENAME_QUESTION: &str = "New name for your saved search:";

async fn prompt_page<A: SiteApp>(State(app): State<Arc<A>>) -> Html<String> {
    let name = app.core().dialogs.snapshot()["saved_search"]
        .as_str()
        .unwrap_or_default()
        .to_string();
    page(
        "Saved search",
        &format!(
            r#"<h1>Saved search</h1>
<p>Name: <span id="name">{shown}</span></p>
<button type="button" id="rename">Rename</button>
<p id="outcome" role="status"></p>
<script>
document.getElementById("rename").addEventListener("click", function () {{
  var name = prompt({question:?}, document.getElementById("name").textContent);
  if (name === null) {{
    document.getElementById("outcome").textContent = "The name was kept.";
    return;
  }}
  fetch("/__lab/dialogs/prompt", {{ method: "POST", body: name }}).then(function () {{
    document.getElementById("name").textContent = name;
    document.getElementById("outcome").textContent = "Renamed to " + name + ".";
  }});
}});
</script>"#,
            shown = super::layout::Esc(&name),
            question = RENAME_QUESTION
        ),
    )
}

async fn draft_page() -> Html<String> {
    page(
        "New message",
        r#"<h1>New message</h1>
<form action="/__lab/dialogs/draft" method="get">
<label for="message">Message</label>
<textarea id="message" name="message"></textarea>
</form>
<p><a href="/__lab/dialogs/listing">Back to your listing</a></p>
<script>
var changed = false;
document.getElementById("message").addEventListener("input", function () { changed = true; });
window.addEventListener("beforeunload", function (e) {
  if (!changed) return;
  e.preventDefault();
  e.returnValue = "";
});
</script>"#,
    )
}

/// What "Save" on the chained page alerts, then asks.
pub const CHAINED_ALERT: &str = "Saved.";
pub const CHAINED_QUESTION: &str = "Publish it now?";

async fn chained_page() -> Html<String> {
    page(
        "Chained dialogs",
        &format!(
            r#"<h1>Chained dialogs</h1>
<button type="button" id="save">Save</button>
<p id="outcome" role="status"></p>
<script>
document.getElementById("save").addEventListener("click", function () {{
  alert({alert:?});
  var yes = confirm({question:?});
  document.getElementById("outcome").textContent = yes ? "Published." : "Not published.";
}});
</script>"#,
            alert = CHAINED_ALERT,
            question = CHAINED_QUESTION
        ),
    )
}

/// The question "Delete" on the late page asks, from a timer.
pub const LATE_QUESTION: &str = "Delete this draft?";

async fn late_page() -> Html<String> {
    page(
        "Late confirm",
        &format!(
            r#"<h1>Late confirm</h1>
<button type="button" id="delete">Delete</button>
<p id="outcome" role="status"></p>
<script>
document.getElementById("delete").addEventListener("click", function () {{
  setTimeout(function () {{
    var yes = confirm({question:?});
    document.getElementById("outcome").textContent = yes ? "Deleted." : "Kept.";
  }}, 300);
}});
</script>"#,
            question = LATE_QUESTION
        ),
    )
}
