//! The HTML shell every page shares, escaping, query strings and pagination.

use std::fmt;

/// Append formatted text to a `String`. Writing into a `String` cannot fail, so the
/// `fmt::Result` is dropped on purpose.
macro_rules! html {
    ($out:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = write!($out, $($arg)*);
    }};
}
pub(crate) use html;

/// Appends an `<option>` for each `(value, label)`, the one whose value is
/// `selected` marked so: every `<select>` the sites draw.
pub fn options<'a>(
    out: &mut String,
    choices: impl IntoIterator<Item = (&'a str, &'a str)>,
    selected: Option<&str>,
) {
    for (value, label) in choices {
        let sel = if Some(value) == selected {
            " selected"
        } else {
            ""
        };
        html!(
            out,
            r#"<option value="{}"{sel}>{}</option>"#,
            Esc(value),
            Esc(label)
        );
    }
}

/// Escape text for HTML element content and quoted attribute values.
pub fn escape(text: &str) -> String {
    Esc(text).to_string()
}

/// Displays its text HTML-escaped, so `format!("<b>{}</b>", Esc(name))` is safe.
pub struct Esc<'a>(pub &'a str);

impl fmt::Display for Esc<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut start = 0;
        for (i, c) in self.0.char_indices() {
            let rep = match c {
                '&' => "&amp;",
                '<' => "&lt;",
                '>' => "&gt;",
                '"' => "&quot;",
                '\'' => "&#39;",
                _ => continue,
            };
            f.write_str(&self.0[start..i])?;
            f.write_str(rep)?;
            start = i + c.len_utf8();
        }
        f.write_str(&self.0[start..])
    }
}

/// A query string from pairs, skipping empty values: `?q=red+shoes&page=2` (or "" if none).
pub fn query(pairs: &[(&str, &str)]) -> String {
    let mut ser = url::form_urlencoded::Serializer::new(String::new());
    let mut any = false;
    for (k, v) in pairs {
        if !v.is_empty() {
            ser.append_pair(k, v);
            any = true;
        }
    }
    if any {
        format!("?{}", ser.finish())
    } else {
        String::new()
    }
}

/// Percent-encode one path or query component.
pub fn encode(text: &str) -> String {
    url::form_urlencoded::byte_serialize(text.as_bytes()).collect()
}

/// Cents as dollars: 129_99 -> "$129.99".
pub fn money(cents: u64) -> String {
    let dollars = cents / 100;
    let mut grouped = String::new();
    let digits = dollars.to_string();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            grouped.push(',');
        }
        grouped.push(c);
    }
    format!("${grouped}.{:02}", cents % 100)
}

/// Which slice of a list one page shows. Pages are numbered from 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pager {
    pub page: usize,
    pub per_page: usize,
    pub total: usize,
}

pub const PER_PAGE: usize = 20;

impl Pager {
    /// `None` when `page` is 0 or past the last page (an empty list still has page 1).
    pub fn new(total: usize, page: usize, per_page: usize) -> Option<Pager> {
        let pager = Pager {
            page,
            per_page: per_page.max(1),
            total,
        };
        (page >= 1 && page <= pager.last_page()).then_some(pager)
    }

    pub fn last_page(&self) -> usize {
        self.total.div_ceil(self.per_page).max(1)
    }

    /// Index range of the items on this page.
    pub fn range(&self) -> std::ops::Range<usize> {
        let start = (self.page.saturating_sub(1) * self.per_page).min(self.total);
        start..(start + self.per_page).min(self.total)
    }

    /// "Showing 21–40 of 312".
    pub fn summary(&self) -> String {
        let r = self.range();
        if r.is_empty() {
            "No results".to_string()
        } else {
            format!("Showing {}–{} of {}", r.start + 1, r.end, self.total)
        }
    }

    /// Previous / numbered / next links; `href(page)` builds each link.
    pub fn nav(&self, href: impl Fn(usize) -> String) -> String {
        let last = self.last_page();
        if last <= 1 {
            return String::new();
        }
        let mut out = String::from(r#"<nav class="pager" aria-label="Pagination">"#);
        if self.page > 1 {
            html!(
                out,
                r#"<a rel="prev" href="{}">← Previous</a>"#,
                Esc(&href(self.page - 1))
            );
        } else {
            out.push_str(r#"<span class="disabled">← Previous</span>"#);
        }
        let mut shown_gap = false;
        for p in 1..=last {
            let near = p.abs_diff(self.page) <= 2 || p == 1 || p == last;
            if !near {
                if !shown_gap {
                    out.push_str(r#"<span class="gap">…</span>"#);
                    shown_gap = true;
                }
                continue;
            }
            shown_gap = false;
            if p == self.page {
                html!(
                    out,
                    r#"<span class="current" aria-current="page">{p}</span>"#
                );
            } else {
                html!(
                    out,
                    r#"<a href="{}" aria-label="Page {p}">{p}</a>"#,
                    Esc(&href(p))
                );
            }
        }
        if self.page < last {
            html!(
                out,
                r#"<a rel="next" href="{}">Next →</a>"#,
                Esc(&href(self.page + 1))
            );
        } else {
            out.push_str(r#"<span class="disabled">Next →</span>"#);
        }
        out.push_str("</nav>");
        out
    }
}

/// What one page puts into the shared shell.
pub struct Shell<'a> {
    pub site_name: &'a str,
    pub title: &'a str,
    /// The site's header content after the brand (navigation, search, account links), as HTML.
    pub header: &'a str,
    /// The main content, as HTML.
    pub body: &'a str,
    pub footer: &'a str,
}

/// A complete HTML document. The stylesheet and script are the site's own, served from `/static`.
pub fn shell(s: &Shell) -> String {
    let mut out = String::with_capacity(s.body.len() + 2048);
    html!(
        out,
        r##"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title} · {site}</title>
<link rel="stylesheet" href="/static/style.css">
<script src="/static/site.js" defer></script>
</head>
<body>
<a class="skip" href="#main">Skip to content</a>
<header class="top">
<div class="wrap top-inner">
<a class="brand" href="/">{site}</a>
{header}
</div>
</header>
<main id="main" class="wrap">
{body}
</main>
<footer class="foot"><div class="wrap">{footer}</div></footer>
</body>
</html>
"##,
        title = Esc(s.title),
        site = Esc(s.site_name),
        header = s.header,
        body = s.body,
        footer = s.footer,
    );
    out
}

/// A product or listing picture drawn as SVG, so pages have images without any network.
pub fn placeholder_svg(label: &str, hue: u32) -> String {
    let hue = hue % 360;
    // Whole words only, so the picture never shows a cut-off word.
    let mut short = String::new();
    for word in label.split_whitespace() {
        if short.chars().count() + word.chars().count() + 1 > 26 {
            break;
        }
        if !short.is_empty() {
            short.push(' ');
        }
        short.push_str(word);
    }
    format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="400" height="300" viewBox="0 0 400 300"><defs><linearGradient id="g" x1="0" y1="0" x2="1" y2="1"><stop offset="0" stop-color="hsl({hue},70%,82%)"/><stop offset="1" stop-color="hsl({h2},60%,62%)"/></linearGradient></defs><rect width="400" height="300" fill="url(#g)"/><circle cx="200" cy="125" r="58" fill="hsl({hue},45%,96%)" opacity="0.8"/><rect x="150" y="95" width="100" height="60" rx="10" fill="hsl({hue},50%,45%)" opacity="0.7"/><text x="200" y="240" font-family="Liberation Sans, DejaVu Sans, sans-serif" font-size="20" text-anchor="middle" fill="hsl({hue},55%,18%)">{text}</text></svg>"##,
        h2 = (hue + 40) % 360,
        text = Esc(&short),
    )
}

/// A flash message box (after a redirect with `?done=...`).
pub fn notice(kind: &str, text: &str) -> String {
    format!(
        r#"<div class="notice {kind}" role="status">{}</div>"#,
        Esc(text)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_replaces_every_html_special_character() {
        assert_eq!(
            escape(r#"<a href="x">Tom & 'Jerry'</a>"#),
            "&lt;a href=&quot;x&quot;&gt;Tom &amp; &#39;Jerry&#39;&lt;/a&gt;"
        );
    }

    #[test]
    fn escape_keeps_plain_and_unicode_text() {
        assert_eq!(escape("café — 5€"), "café — 5€");
        assert_eq!(escape(""), "");
        assert_eq!(escape("&&"), "&amp;&amp;");
    }

    #[test]
    fn query_skips_empty_values_and_encodes() {
        assert_eq!(query(&[("q", "red shoes"), ("page", "")]), "?q=red+shoes");
        assert_eq!(query(&[("q", "")]), "");
        assert_eq!(query(&[("q", "a&b=c")]), "?q=a%26b%3Dc");
    }

    #[test]
    fn money_formats_cents_with_grouping() {
        assert_eq!(money(0), "$0.00");
        assert_eq!(money(1299), "$12.99");
        assert_eq!(money(123_456_789), "$1,234,567.89");
    }

    #[test]
    fn pager_rejects_page_zero_and_pages_past_the_end() {
        assert!(Pager::new(45, 0, 20).is_none());
        assert!(Pager::new(45, 4, 20).is_none());
        assert!(Pager::new(0, 1, 20).is_some());
        assert!(Pager::new(0, 2, 20).is_none());
    }

    #[test]
    fn pager_slices_the_last_partial_page() {
        let p = Pager::new(45, 3, 20).expect("page 3 of 45 items exists");
        assert_eq!(p.last_page(), 3);
        assert_eq!(p.range(), 40..45);
        assert_eq!(p.summary(), "Showing 41–45 of 45");
    }

    #[test]
    fn options_mark_the_selected_value_and_escape_the_labels() {
        let mut out = String::new();
        options(
            &mut out,
            [("cars", "Cars & Trucks"), ("bikes", "Bikes")],
            Some("bikes"),
        );
        assert_eq!(
            out,
            r#"<option value="cars">Cars &amp; Trucks</option><option value="bikes" selected>Bikes</option>"#
        );
    }

    #[test]
    fn pager_nav_links_previous_and_next() {
        let p = Pager::new(100, 2, 20).expect("page 2 exists");
        let nav = p.nav(|n| format!("/list?page={n}"));
        assert!(nav.contains(r#"rel="prev" href="/list?page=1""#));
        assert!(nav.contains(r#"rel="next" href="/list?page=3""#));
        assert!(nav.contains(r#"aria-current="page">2<"#));
        assert!(
            Pager::new(5, 1, 20)
                .expect("one page")
                .nav(|_| String::new())
                .is_empty()
        );
    }

    #[test]
    fn placeholder_svg_escapes_its_label() {
        let svg = placeholder_svg("<Tom & Jerry>", 400);
        assert!(svg.contains("&lt;Tom &amp; Jerry&gt;"));
        assert!(svg.contains("hsl(40,"));
    }

    #[test]
    fn shell_escapes_title_but_not_body() {
        let page = shell(&Shell {
            site_name: "Shop",
            title: "<x>",
            header: "",
            body: "<p>hi</p>",
            footer: "",
        });
        assert!(page.contains("<title>&lt;x&gt; · Shop</title>"));
        assert!(page.contains("<p>hi</p>"));
        assert!(page.starts_with("<!DOCTYPE html>"));
    }
}
