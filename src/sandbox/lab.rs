//! Test pages for how the browser adapter settles after an action, on every site under
//! `/__lab/` (like `/__reset`, not part of what an agent is asked to do):
//! - `/__lab/late`: "Fetch slow answers" fetches three answers the server holds back 150, 500
//!   and 1,500 ms; "Fetch later" starts three fetches 150, 500 and 1,500 ms after the click;
//!   "Keep changing" rewrites a counter every 20 ms, for good; "Nothing happens" has no
//!   handler. Each answer is inserted into the page when it arrives, so an observation shows
//!   which ones the settle waited for. "Drop a loading frame" adds a frame whose document is
//!   held back and removes it 50 ms later; "Open a slow frame" adds one that stays loading for
//!   [`MAX_DELAY_MS`] (ad and tracker frames do both on real sites).
//! - `/__lab/answer/{ms}`: a line of text, sent `ms` milliseconds late (at most [`MAX_DELAY_MS`]).

use std::time::Duration;

use axum::Router;
use axum::extract::Path;
use axum::http::header;
use axum::response::{Html, IntoResponse};
use axum::routing::get;

/// The longest an answer is held back: more would only tie up the server.
pub const MAX_DELAY_MS: u64 = 5_000;

/// The delays the page uses, in milliseconds.
pub const DELAYS_MS: [u64; 3] = [150, 500, 1_500];

pub fn routes<S: Clone + Send + Sync + 'static>() -> Router<S> {
    Router::new()
        .route("/__lab/late", get(late_page))
        .route("/__lab/answer/{ms}", get(answer))
}

/// The text the answer held back `ms` milliseconds carries.
pub fn answer_text(ms: u64) -> String {
    format!("answered after {ms} ms")
}

async fn answer(Path(ms): Path<u64>) -> impl IntoResponse {
    let ms = ms.min(MAX_DELAY_MS);
    tokio::time::sleep(Duration::from_millis(ms)).await;
    (
        [
            (header::CONTENT_TYPE, "text/plain; charset=utf-8"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        answer_text(ms),
    )
}

async fn late_page() -> Html<String> {
    let delays = DELAYS_MS.map(|d| d.to_string()).join(", ");
    let max = MAX_DELAY_MS;
    Html(format!(
        r#"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>Late answers</title></head>
<body>
<h1>Late answers</h1>
<button type="button" id="slow">Fetch slow answers</button>
<button type="button" id="later">Fetch later</button>
<button type="button" id="restless">Keep changing</button>
<button type="button" id="nothing">Nothing happens</button>
<button type="button" id="drop">Drop a loading frame</button>
<button type="button" id="frame">Open a slow frame</button>
<p id="counter">0</p>
<ul id="answers" aria-label="Answers"></ul>
<script>
(function () {{
  "use strict";
  var delays = [{delays}];
  var list = document.getElementById("answers");
  function show(label, url) {{
    fetch(url, {{ cache: "no-store" }})
      .then(function (r) {{ return r.text(); }})
      .then(function (text) {{
        var li = document.createElement("li");
        li.textContent = label + ": " + text;
        list.appendChild(li);
      }});
  }}
  document.getElementById("slow").addEventListener("click", function () {{
    delays.forEach(function (ms) {{ show("slow", "/__lab/answer/" + ms); }});
  }});
  document.getElementById("later").addEventListener("click", function () {{
    delays.forEach(function (ms) {{
      setTimeout(function () {{ show("later " + ms + " ms", "/__lab/answer/0"); }}, ms);
    }});
  }});
  function frame() {{
    var f = document.createElement("iframe");
    f.src = "/__lab/answer/{max}";
    f.title = "Slow frame";
    document.body.appendChild(f);
    return f;
  }}
  document.getElementById("drop").addEventListener("click", function () {{
    var f = frame();
    setTimeout(function () {{ f.remove(); }}, 50);
  }});
  document.getElementById("frame").addEventListener("click", function () {{ frame(); }});
  document.getElementById("restless").addEventListener("click", function () {{
    var counter = document.getElementById("counter");
    var n = 0;
    setInterval(function () {{ counter.textContent = String(++n); }}, 20);
  }});
}})();
</script>
</body></html>"#
    ))
}
