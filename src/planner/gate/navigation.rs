//! Where an agent may go: the schemes that are never opened (local files,
//! the browser's own pages) and the hosts a URL names, judged as the browser
//! parses and opens the URL.

use crate::domain::url::normalize_url;

pub(super) fn host_of(url: &str) -> Option<String> {
    url::Url::parse(url)
        .ok()
        .and_then(|u| u.host_str().map(str::to_lowercase))
}

/// Why a URL of scheme `scheme` is refused, if it is: local files and the
/// browser's own pages. `shown` is how the reason names the URL.
fn refused_scheme(shown: &str, scheme: &str, blank: bool) -> Option<String> {
    match scheme {
        "file" => Some(format!(
            "`{shown}` is a local file; agents may not read the disk"
        )),
        "chrome" | "chrome-untrusted" | "chrome-extension" | "chrome-search" | "devtools"
        | "view-source" | "javascript" | "data" | "blob" | "filesystem" => {
            Some(format!("`{shown}` is a browser-internal URL"))
        }
        "about" if !blank => Some(format!("`{shown}` is a browser-internal URL")),
        _ => None,
    }
}

/// A URL shown in a reason with its tabs and control characters visible:
/// they are what hid the scheme from a reader.
fn shown(url: &str) -> String {
    url.escape_debug().to_string()
}

/// Why a link target (or a form's address, or a key press's) may not be
/// followed: the URL as the browser parses it (WHATWG, as the `url` crate
/// does: tabs and newlines dropped anywhere, control characters trimmed), so
/// `fi\tle:` is judged as the `file:` it opens.
pub(super) fn forbidden(url: &str) -> Option<String> {
    // A target that does not parse is not followed by the browser either.
    let parsed = url::Url::parse(url).ok()?;
    refused_scheme(
        &shown(url),
        parsed.scheme(),
        parsed.as_str() == "about:blank",
    )
}

/// Why an agent may not navigate to `url` (a `goto`, a start URL): judged as
/// the browser will open it, after the same normalisation navigation applies.
/// Only web pages and the blank page are allowed: the normaliser also takes
/// local files for `observe FILE`, which an agent may never open; a URL that
/// cannot be normalised is refused rather than guessed at.
pub(super) fn forbidden_navigation(url: &str) -> Option<String> {
    if let Some(reason) = forbidden(url) {
        return Some(reason);
    }
    let opened = match normalize_url(url) {
        Ok(opened) => opened,
        Err(e) => return Some(format!("`{}` cannot be opened: {e}", shown(url))),
    };
    let Ok(parsed) = url::Url::parse(&opened) else {
        return Some(format!("`{}` cannot be opened", shown(url)));
    };
    let blank = parsed.as_str() == "about:blank";
    if let Some(reason) = refused_scheme(&shown(url), parsed.scheme(), blank) {
        return Some(reason);
    }
    match parsed.scheme() {
        "http" | "https" => None,
        "about" if blank => None,
        other => Some(format!(
            "`{}` opens a `{other}:` URL; agents only open web pages",
            shown(url)
        )),
    }
}

#[cfg(test)]
mod tests {
    use crate::domain::{Action, Observation};
    use crate::planner::gate::fixtures::{click, el, guarded, page};
    use crate::planner::gate::{Autonomy, GateRules, GateVerdict, assess, refused_start};

    #[test]
    fn files_and_browser_pages_are_always_refused() {
        let auto = GateRules {
            autonomy: Autonomy::Auto,
            ..guarded()
        };
        for url in [
            "file:///etc/passwd",
            "chrome://settings",
            "about:config",
            "javascript:alert(1)",
        ] {
            let v = assess(
                &Action::Goto { url: url.into() },
                &page(),
                None,
                &[],
                None,
                &auto,
            );
            assert!(matches!(v, GateVerdict::Refuse { .. }), "{url}: {v:?}");
        }
        assert!(matches!(
            assess(&click(4), &page(), None, &[], None, &auto),
            GateVerdict::Refuse { .. }
        ));
    }

    #[test]
    fn refused_start_urls_follow_the_goto_rules() {
        for url in [
            "file:///etc/passwd",
            "chrome://settings",
            "chrome-untrusted://terminal",
            "devtools://devtools/bundled/inspector.html",
            "view-source:http://127.0.0.1/",
            "filesystem:http://127.0.0.1/temporary/x",
            "javascript:alert(1)",
            "data:text/html,<p>hi",
            "FILE:///etc/passwd",
        ] {
            assert!(refused_start(url).is_some(), "{url}");
        }
        assert!(refused_start("http://127.0.0.1:8080/").is_none());
        assert!(refused_start("about:blank").is_none());
    }

    #[test]
    fn a_scheme_hidden_by_tabs_newlines_or_control_characters_is_still_refused() {
        let auto = GateRules {
            autonomy: Autonomy::Auto,
            ..guarded()
        };
        for url in [
            "fi\tle:///etc/passwd",
            "fi\nle:///etc/passwd",
            "\u{1}chrome://settings",
            " \u{1f}file:///etc/passwd",
            "java\tscript:alert(1)",
            "\u{0}javascript:alert(1)",
            "chr\rome://settings",
        ] {
            let v = assess(
                &Action::Goto { url: url.into() },
                &page(),
                None,
                &[],
                None,
                &auto,
            );
            assert!(matches!(v, GateVerdict::Refuse { .. }), "{url:?}: {v:?}");
            assert!(refused_start(url).is_some(), "start {url:?}");
        }
        let mut hidden = el(6, "link", "Local");
        hidden.href = Some("fi\tle:///etc/passwd".into());
        let obs = Observation {
            elements: vec![hidden],
            ..page()
        };
        assert!(matches!(
            assess(&click(6), &obs, None, &[], None, &auto),
            GateVerdict::Refuse { .. }
        ));
    }

    #[test]
    fn agent_navigation_opens_only_web_pages_and_nothing_unparseable() {
        for url in [
            "ftp://x.test/",
            "http://",
            "ws://127.0.0.1/",
            "chrome-error://x",
        ] {
            assert!(refused_start(url).is_some(), "{url:?}");
        }
        for url in ["127.0.0.1:8080/shop", "localhost:8080", "example.com"] {
            assert!(refused_start(url).is_none(), "{url:?}");
        }
    }
}
