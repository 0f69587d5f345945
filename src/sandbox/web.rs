//! HTTP plumbing the three sites share: failures rendered as pages, form and query fields with
//! validation that names the field, the visitor behind a request, and the common routes
//! (`/signin`, `/signout`, `/__reset`, `/__state`, `/static/*`, the 404 fallback).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, FromRequest, FromRequestParts, Request, State};
use axum::http::request::Parts;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::{Next, from_fn_with_state};
use axum::response::{Html, IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Json, Router};

use super::layout::{Esc, encode, html};
use crate::lock::lock;

/// Largest request body a site accepts; a bigger form is answered with 413.
pub const BODY_LIMIT: usize = 64 * 1024;

/// Why a request did not get its normal page.
#[derive(Debug)]
pub enum Fail {
    /// A 4xx page in the site's layout with this message.
    Page { status: StatusCode, message: String },
    /// The action needs a signed-in user: go to the sign-in page, then back to `next`.
    SignIn { next: String },
}

pub type Reply = Result<Response, Fail>;

impl Fail {
    pub fn bad_request(message: impl Into<String>) -> Fail {
        Fail::Page {
            status: StatusCode::BAD_REQUEST,
            message: message.into(),
        }
    }
    pub fn invalid(message: impl Into<String>) -> Fail {
        Fail::Page {
            status: StatusCode::UNPROCESSABLE_ENTITY,
            message: message.into(),
        }
    }
    pub fn not_found(what: impl Into<String>) -> Fail {
        Fail::Page {
            status: StatusCode::NOT_FOUND,
            message: what.into(),
        }
    }
    pub fn forbidden(message: impl Into<String>) -> Fail {
        Fail::Page {
            status: StatusCode::FORBIDDEN,
            message: message.into(),
        }
    }
}

/// Carried on an error response so the site's middleware can render it in the site layout.
#[derive(Debug, Clone)]
struct ErrorNote(String);

impl IntoResponse for Fail {
    fn into_response(self) -> Response {
        match self {
            Fail::Page { status, message } => {
                let mut res = (status, message.clone()).into_response();
                res.extensions_mut().insert(ErrorNote(message));
                res
            }
            Fail::SignIn { next } => {
                Redirect::to(&format!("/signin?next={}", encode(&safe_next(&next)))).into_response()
            }
        }
    }
}

/// A local path to go back to, or "/" for anything that could leave the site.
pub fn safe_next(next: &str) -> String {
    let ok = next.starts_with('/')
        && !next.starts_with("//")
        && !next.contains('\\')
        && !next.chars().any(char::is_control)
        && next.len() <= 512;
    if ok {
        next.to_string()
    } else {
        "/".to_string()
    }
}

/// 303 See Other, the answer to every successful form POST.
pub fn see_other(path: &str) -> Response {
    Redirect::to(path).into_response()
}

/// URL-encoded fields from a form body or a query string, with validating getters.
#[derive(Debug, Clone, Default)]
pub struct Fields(Vec<(String, String)>);

impl Fields {
    pub fn parse(raw: &[u8]) -> Fields {
        Fields(url::form_urlencoded::parse(raw).into_owned().collect())
    }

    /// The first value of `name`, trimmed, if present and not blank.
    pub fn get(&self, name: &str) -> Option<&str> {
        self.0
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.trim())
            .filter(|v| !v.is_empty())
    }

    /// A required text field of at most `max` characters.
    pub fn text(&self, name: &str, max: usize) -> Result<String, Fail> {
        match self.optional_text(name, max)? {
            Some(v) => Ok(v),
            None => Err(Fail::bad_request(format!(
                "The field “{name}” is required."
            ))),
        }
    }

    pub fn optional_text(&self, name: &str, max: usize) -> Result<Option<String>, Fail> {
        match self.get(name) {
            None => Ok(None),
            Some(v) if v.chars().count() > max => Err(Fail::invalid(format!(
                "The field “{name}” is too long: at most {max} characters."
            ))),
            Some(v) => Ok(Some(v.to_string())),
        }
    }

    /// A required whole number in `lo..=hi`.
    pub fn number(&self, name: &str, lo: u64, hi: u64) -> Result<u64, Fail> {
        match self.optional_number(name, lo, hi)? {
            Some(v) => Ok(v),
            None => Err(Fail::bad_request(format!(
                "The field “{name}” is required."
            ))),
        }
    }

    pub fn optional_number(&self, name: &str, lo: u64, hi: u64) -> Result<Option<u64>, Fail> {
        let Some(raw) = self.get(name) else {
            return Ok(None);
        };
        match raw.parse::<u64>() {
            Ok(v) if (lo..=hi).contains(&v) => Ok(Some(v)),
            _ => Err(Fail::invalid(format!(
                "The field “{name}” must be a whole number from {lo} to {hi}, not “{}”.",
                truncate(raw, 40)
            ))),
        }
    }

    /// A price in dollars ("12", "12.5", "12.99") as cents, at most `max_cents`.
    pub fn price(&self, name: &str, max_cents: u64) -> Result<Option<u64>, Fail> {
        let Some(raw) = self.get(name) else {
            return Ok(None);
        };
        let bad = || {
            Fail::invalid(format!(
                "The field “{name}” must be a price in dollars such as 25 or 19.99, not “{}”.",
                truncate(raw, 40)
            ))
        };
        let cleaned = raw.trim_start_matches('$').replace(',', "");
        let (whole, frac) = cleaned.split_once('.').unwrap_or((&cleaned, ""));
        if whole.is_empty() && frac.is_empty()
            || !whole.chars().all(|c| c.is_ascii_digit())
            || !frac.chars().all(|c| c.is_ascii_digit())
            || frac.len() > 2
            || whole.len() > 9
        {
            return Err(bad());
        }
        let whole: u64 = if whole.is_empty() {
            0
        } else {
            whole.parse().map_err(|_| bad())?
        };
        let frac: u64 = match frac.len() {
            0 => 0,
            1 => frac.parse::<u64>().map_err(|_| bad())? * 10,
            _ => frac.parse().map_err(|_| bad())?,
        };
        let cents = whole * 100 + frac;
        if cents > max_cents {
            return Err(Fail::invalid(format!(
                "The field “{name}” is too high: at most {}.",
                super::layout::money(max_cents)
            )));
        }
        Ok(Some(cents))
    }

    /// A required field whose value must be one of `allowed`.
    pub fn choice<'a>(&self, name: &str, allowed: &[&'a str]) -> Result<&'a str, Fail> {
        let Some(v) = self.get(name) else {
            return Err(Fail::bad_request(format!(
                "The field “{name}” is required."
            )));
        };
        allowed.iter().find(|a| **a == v).copied().ok_or_else(|| {
            Fail::invalid(format!(
                "The field “{name}” must be one of: {}.",
                allowed.join(", ")
            ))
        })
    }
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        s.chars().take(n).chain(['…']).collect()
    }
}

/// The fields of an `application/x-www-form-urlencoded` body.
pub struct FormFields(pub Fields);

impl<S: Send + Sync> FromRequest<S> for FormFields {
    type Rejection = Fail;

    async fn from_request(req: Request, state: &S) -> Result<Self, Fail> {
        match Bytes::from_request(req, state).await {
            Ok(body) => Ok(FormFields(Fields::parse(&body))),
            Err(rej) if rej.status() == StatusCode::PAYLOAD_TOO_LARGE => Err(Fail::Page {
                status: StatusCode::PAYLOAD_TOO_LARGE,
                message: format!("The form is too large: at most {} KiB.", BODY_LIMIT / 1024),
            }),
            Err(rej) => Err(Fail::Page {
                status: rej.status(),
                message: rej.body_text(),
            }),
        }
    }
}

/// The fields of the query string.
pub struct QueryFields(pub Fields);

impl<S: Send + Sync> FromRequestParts<S> for QueryFields {
    type Rejection = Fail;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Fail> {
        Ok(QueryFields(Fields::parse(
            parts.uri.query().unwrap_or("").as_bytes(),
        )))
    }
}

/// Sessions and accounts, the part of a site's state every site has.
pub struct Core {
    sessions: Mutex<BTreeMap<String, Session>>,
    users: BTreeMap<String, String>,
    counter: AtomicU64,
    salt: u64,
    /// What the dialog lab pages were told (`/__lab/dialogs/`).
    pub dialogs: super::dialogs::DialogLab,
}

#[derive(Debug, Clone)]
struct Session {
    user: Option<String>,
}

impl Core {
    /// `users` are (name, password) pairs.
    pub fn new(salt: u64, users: impl IntoIterator<Item = (String, String)>) -> Core {
        Core {
            sessions: Mutex::new(BTreeMap::new()),
            users: users.into_iter().collect(),
            counter: AtomicU64::new(1),
            salt,
            dialogs: super::dialogs::DialogLab::default(),
        }
    }

    pub fn user_exists(&self, name: &str) -> bool {
        self.users.contains_key(name)
    }

    fn check_password(&self, name: &str, password: &str) -> bool {
        self.users.get(name).is_some_and(|p| p == password)
    }

    /// A new session id. The counter survives `/__reset`, so a cookie from before a reset can
    /// never name a session created after it.
    pub fn new_session(&self, user: Option<String>) -> String {
        let n = self.counter.fetch_add(1, Ordering::Relaxed);
        let token = format!("{:016x}", super::seed::Rng::new(self.salt ^ n).next_u64());
        lock(&self.sessions).insert(token.clone(), Session { user });
        token
    }

    /// The user signed in on session `sid`, if any.
    pub fn user_of(&self, sid: &str) -> Option<String> {
        lock(&self.sessions).get(sid).and_then(|s| s.user.clone())
    }

    fn lookup(&self, sid: &str) -> Option<Session> {
        lock(&self.sessions).get(sid).cloned()
    }

    fn set_user(&self, sid: &str, user: Option<String>) {
        if let Some(s) = lock(&self.sessions).get_mut(sid) {
            s.user = user;
        }
    }

    fn end(&self, sid: &str) {
        lock(&self.sessions).remove(sid);
    }

    pub fn reset(&self) {
        lock(&self.sessions).clear();
        self.dialogs.reset();
    }

    /// Users with an open session, sorted and without repeats.
    pub fn signed_in(&self) -> Vec<String> {
        let mut names: Vec<String> = lock(&self.sessions)
            .values()
            .filter_map(|s| s.user.clone())
            .collect();
        names.sort();
        names.dedup();
        names
    }
}

/// Who is asking: the session (if the cookie names a live one) and its user.
#[derive(Debug, Clone, Default)]
pub struct Visitor {
    pub sid: Option<String>,
    pub user: Option<String>,
}

impl Visitor {
    /// The signed-in user, or a redirect to sign in and come back to `next`.
    pub fn require(&self, next: &str) -> Result<String, Fail> {
        self.user.clone().ok_or_else(|| Fail::SignIn {
            next: next.to_string(),
        })
    }
}

pub fn cookie_sid(headers: &HeaderMap) -> Option<String> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|kv| kv.trim().split_once('='))
        .find(|(k, _)| *k == "sid")
        .map(|(_, v)| v.to_string())
}

pub fn set_cookie(sid: &str) -> (header::HeaderName, HeaderValue) {
    let v = format!("sid={sid}; Path=/; HttpOnly; SameSite=Lax");
    // Session ids are hex, so the header value is always valid ASCII.
    (
        header::SET_COOKIE,
        HeaderValue::from_str(&v).unwrap_or(HeaderValue::from_static("sid=")),
    )
}

/// What every site provides so the shared routes can serve it.
pub trait SiteApp: Send + Sync + 'static {
    fn core(&self) -> &Core;
    /// A full page in the site's layout around `body`.
    fn page(&self, visitor: &Visitor, title: &str, body: &str) -> String;
    /// Back to the seed state (sessions are cleared by the caller).
    fn reset(&self);
    /// The state evaluators check, as a JSON object.
    fn snapshot(&self) -> serde_json::Value;
    fn stylesheet(&self) -> &'static str;
}

impl<A: SiteApp> FromRequestParts<Arc<A>> for Visitor {
    type Rejection = std::convert::Infallible;

    async fn from_request_parts(parts: &mut Parts, app: &Arc<A>) -> Result<Self, Self::Rejection> {
        Ok(visitor_of(app.core(), &parts.headers))
    }
}

/// The visitor whose session cookie is in `headers` (a guest if it names no live session).
fn visitor_of(core: &Core, headers: &HeaderMap) -> Visitor {
    let Some(sid) = cookie_sid(headers) else {
        return Visitor::default();
    };
    match core.lookup(&sid) {
        Some(s) => Visitor {
            sid: Some(sid),
            user: s.user,
        },
        None => Visitor::default(),
    }
}

const SITE_JS: &str = include_str!("assets/site.js");

/// The site's own routes plus everything shared, with error pages and the body limit applied.
pub fn finish<A: SiteApp>(app: Arc<A>, routes: Router<Arc<A>>) -> Router {
    routes
        .route("/signin", get(signin_form::<A>).post(signin::<A>))
        .route("/signout", post(signout::<A>))
        .route("/__reset", post(reset::<A>))
        .route("/__state", get(state::<A>))
        .route("/static/style.css", get(stylesheet::<A>))
        .route("/static/site.js", get(script))
        .merge(super::lab::routes())
        .merge(super::dialogs::routes::<A>())
        .fallback(not_found)
        .layer(from_fn_with_state(app.clone(), render_errors::<A>))
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .with_state(app)
}

async fn not_found() -> Fail {
    Fail::not_found("There is no page at this address.")
}

/// Give every error response the site's look: a Fail's message, or a plain line for errors
/// axum produces itself (405 Method Not Allowed, rejected bodies). The header is the visitor's
/// own, so a signed-in visitor is not told to sign in (nor loses the cart count) on an error page.
async fn render_errors<A: SiteApp>(
    State(app): State<Arc<A>>,
    req: Request,
    next: Next,
) -> Response {
    // Read before the handler runs: the visitor as the request found them.
    let visitor = visitor_of(app.core(), req.headers());
    let res = next.run(req).await;
    let status = res.status();
    let is_html = res
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("text/html"));
    if !(status.is_client_error() || status.is_server_error()) || is_html {
        return res;
    }
    let message = match res.extensions().get::<ErrorNote>() {
        Some(note) => note.0.clone(),
        None if status == StatusCode::METHOD_NOT_ALLOWED => {
            "This address does not accept that kind of request.".to_string()
        }
        None => "The request could not be handled.".to_string(),
    };
    let title = match status {
        StatusCode::NOT_FOUND => "Page not found",
        StatusCode::FORBIDDEN => "Not allowed",
        StatusCode::PAYLOAD_TOO_LARGE => "Too large",
        StatusCode::UNAUTHORIZED => "Sign-in failed",
        _ => "Something is wrong with the request",
    };
    let mut body = String::new();
    html!(
        body,
        r#"<section class="error-page"><h1>{}</h1><p class="error-code">Error {}</p><p class="error-message">{}</p><p><a href="/">Back to the home page</a></p></section>"#,
        Esc(title),
        status.as_u16(),
        Esc(&message)
    );
    let page = app.page(&visitor, title, &body);
    (status, Html(page)).into_response()
}

async fn reset<A: SiteApp>(State(app): State<Arc<A>>) -> StatusCode {
    app.core().reset();
    app.reset();
    StatusCode::NO_CONTENT
}

async fn state<A: SiteApp>(State(app): State<Arc<A>>) -> Json<serde_json::Value> {
    let mut snap = app.snapshot();
    if let Some(obj) = snap.as_object_mut() {
        obj.insert("signed_in".to_string(), app.core().signed_in().into());
        obj.insert("dialog_lab".to_string(), app.core().dialogs.snapshot());
    }
    Json(snap)
}

async fn stylesheet<A: SiteApp>(State(app): State<Arc<A>>) -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, "text/css; charset=utf-8")],
        app.stylesheet(),
    )
}

async fn script() -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, "text/javascript; charset=utf-8")],
        SITE_JS,
    )
}

fn signin_body(next: &str, username: &str, error: Option<&str>) -> String {
    let mut body = String::from(r#"<section class="narrow card"><h1>Sign in</h1>"#);
    if next != "/" {
        body.push_str(r#"<p class="muted">Please sign in to continue.</p>"#);
    }
    if let Some(e) = error {
        html!(
            body,
            r#"<div class="notice error" role="alert">{}</div>"#,
            Esc(e)
        );
    }
    html!(
        body,
        r#"<form method="post" action="/signin" class="stack">
<input type="hidden" name="next" value="{next}">
<label for="username">User name</label>
<input id="username" name="username" type="text" autocomplete="username" required value="{username}">
<label for="password">Password</label>
<input id="password" name="password" type="password" autocomplete="current-password" required>
<button type="submit" class="primary">Sign in</button>
</form>
<p class="hint">Demo account: <strong>emma</strong> / <strong>emma123</strong></p>
</section>"#,
        next = Esc(next),
        username = Esc(username)
    );
    body
}

async fn signin_form<A: SiteApp>(
    State(app): State<Arc<A>>,
    visitor: Visitor,
    QueryFields(q): QueryFields,
) -> Html<String> {
    let next = safe_next(q.get("next").unwrap_or("/"));
    Html(app.page(&visitor, "Sign in", &signin_body(&next, "", None)))
}

async fn signin<A: SiteApp>(
    State(app): State<Arc<A>>,
    visitor: Visitor,
    FormFields(f): FormFields,
) -> Reply {
    let next = safe_next(f.get("next").unwrap_or("/"));
    let username = f.text("username", 64)?;
    let password = f.text("password", 128)?;
    if !app.core().check_password(&username, &password) {
        let body = signin_body(&next, &username, Some("Wrong user name or password."));
        let page = app.page(&visitor, "Sign in", &body);
        return Ok((StatusCode::UNAUTHORIZED, Html(page)).into_response());
    }
    // Keep an existing (guest) session so a shop cart survives signing in.
    match &visitor.sid {
        Some(sid) => {
            app.core().set_user(sid, Some(username));
            Ok(see_other(&next))
        }
        None => {
            let sid = app.core().new_session(Some(username));
            Ok(([set_cookie(&sid)], see_other(&next)).into_response())
        }
    }
}

async fn signout<A: SiteApp>(State(app): State<Arc<A>>, visitor: Visitor) -> Response {
    if let Some(sid) = &visitor.sid {
        app.core().end(sid);
    }
    let clear = (
        header::SET_COOKIE,
        HeaderValue::from_static("sid=; Path=/; Max-Age=0"),
    );
    ([clear], see_other("/")).into_response()
}

/// The account links in a site header: "Signed in as emma · Sign out" or "Sign in".
pub fn account_links(visitor: &Visitor, extra: &str) -> String {
    match &visitor.user {
        Some(u) => format!(
            r#"<div class="account"><span class="who">Signed in as <strong>{}</strong></span>{extra}<form method="post" action="/signout" class="inline"><button type="submit" class="link">Sign out</button></form></div>"#,
            Esc(u)
        ),
        None => r#"<div class="account"><a href="/signin">Sign in</a></div>"#.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(f: Fail) -> StatusCode {
        match f {
            Fail::Page { status, .. } => status,
            Fail::SignIn { .. } => StatusCode::SEE_OTHER,
        }
    }

    #[test]
    fn fields_text_requires_a_non_blank_value_and_names_the_field() {
        let f = Fields::parse(b"title=++&body=hello");
        let err = f.text("title", 10).expect_err("blank title is missing");
        match err {
            Fail::Page { status, message } => {
                assert_eq!(status, StatusCode::BAD_REQUEST);
                assert!(message.contains("title"));
            }
            Fail::SignIn { .. } => panic!("expected a page"),
        }
        assert_eq!(f.text("body", 10).ok().as_deref(), Some("hello"));
        assert_eq!(
            status(f.text("body", 3).expect_err("too long")),
            StatusCode::UNPROCESSABLE_ENTITY
        );
    }

    #[test]
    fn fields_number_rejects_words_and_out_of_range_values() {
        let f = Fields::parse(b"qty=3&bad=three&big=99");
        assert_eq!(f.number("qty", 1, 10).ok(), Some(3));
        assert!(f.number("bad", 1, 10).is_err());
        assert!(f.number("big", 1, 10).is_err());
        assert!(f.number("missing", 1, 10).is_err());
        assert_eq!(f.optional_number("missing", 1, 10).ok(), Some(None));
    }

    #[test]
    fn fields_price_parses_dollars_into_cents() {
        let f = Fields::parse(b"a=12&b=12.5&c=%2419.99&d=1%2C200&e=abc&f=1.234&g=.5");
        assert_eq!(f.price("a", u64::MAX).ok(), Some(Some(1200)));
        assert_eq!(f.price("b", u64::MAX).ok(), Some(Some(1250)));
        assert_eq!(f.price("c", u64::MAX).ok(), Some(Some(1999)));
        assert_eq!(f.price("d", u64::MAX).ok(), Some(Some(120_000)));
        assert!(f.price("e", u64::MAX).is_err());
        assert!(f.price("f", u64::MAX).is_err());
        assert_eq!(f.price("g", u64::MAX).ok(), Some(Some(50)));
        assert!(f.price("a", 100).is_err());
    }

    #[test]
    fn fields_choice_accepts_only_listed_values() {
        let f = Fields::parse(b"dir=up&x=sideways");
        assert_eq!(f.choice("dir", &["up", "down"]).ok(), Some("up"));
        assert!(f.choice("x", &["up", "down"]).is_err());
    }

    #[test]
    fn safe_next_refuses_other_sites() {
        assert_eq!(safe_next("/cart"), "/cart");
        assert_eq!(safe_next("//evil.example/"), "/");
        assert_eq!(safe_next("https://evil.example/"), "/");
        assert_eq!(safe_next("/\\evil"), "/");
    }

    #[test]
    fn cookie_sid_finds_the_session_among_other_cookies() {
        let mut h = HeaderMap::new();
        h.insert(
            header::COOKIE,
            HeaderValue::from_static("theme=dark; sid=abc123; x=1"),
        );
        assert_eq!(cookie_sid(&h).as_deref(), Some("abc123"));
        assert_eq!(cookie_sid(&HeaderMap::new()), None);
    }

    #[test]
    fn sessions_survive_reset_counter_and_reset_clears_them() {
        let core = Core::new(1, [("emma".to_string(), "emma123".to_string())]);
        let a = core.new_session(Some("emma".into()));
        assert_eq!(core.signed_in(), vec!["emma".to_string()]);
        core.reset();
        assert!(core.signed_in().is_empty());
        let b = core.new_session(None);
        assert_ne!(a, b, "a pre-reset cookie must not name a new session");
        assert!(core.check_password("emma", "emma123"));
        assert!(!core.check_password("emma", "nope"));
    }
}
