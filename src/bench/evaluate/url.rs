//! The navigation evaluator: the final page's path and query, read as the
//! sandbox sites read them.

use std::collections::BTreeMap;

use super::Verdict;

pub(super) fn url_matches(
    path: &str,
    query: &BTreeMap<String, String>,
    final_url: &str,
) -> Verdict {
    let expected = describe_url(path, query);
    // Relative URLs are allowed so evaluators can be checked on paths alone; the base host is
    // never compared.
    let base = url::Url::parse("http://sandbox.invalid/").ok();
    let parsed = url::Url::options().base_url(base.as_ref()).parse(final_url);
    let Ok(url) = parsed else {
        return Verdict::fail(format!(
            "expected the page {expected}; the final URL {final_url:?} does not parse"
        ));
    };
    let found = match url.query() {
        Some(q) => format!("{}?{q}", url.path()),
        None => url.path().to_string(),
    };
    if trim_slash(url.path()) != trim_slash(path) {
        return Verdict::fail(format!("expected the page {expected}; found {found}"));
    }
    // Read the query as the sites do: the first occurrence of a name counts, and a blank
    // value is the same as no value.
    let mut first: BTreeMap<String, String> = BTreeMap::new();
    for (k, v) in url.query_pairs() {
        first
            .entry(k.into_owned())
            .or_insert_with(|| v.trim().to_string());
    }
    let actual: BTreeMap<String, String> =
        first.into_iter().filter(|(_, v)| !v.is_empty()).collect();
    let wanted: BTreeMap<String, String> = query
        .iter()
        .map(|(k, v)| (k.clone(), v.trim().to_string()))
        .collect();
    if actual == wanted {
        Verdict::pass(format!("the final page is {expected}"))
    } else {
        Verdict::fail(format!("expected the page {expected}; found {found}"))
    }
}

fn trim_slash(path: &str) -> &str {
    let t = path.trim_end_matches('/');
    if t.is_empty() { "/" } else { t }
}

fn describe_url(path: &str, query: &BTreeMap<String, String>) -> String {
    if query.is_empty() {
        return path.to_string();
    }
    let pairs: Vec<String> = query.iter().map(|(k, v)| format!("{k}={v}")).collect();
    format!("{path}?{}", pairs.join("&"))
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use crate::bench::evaluate::{Evaluator, Outcome, evaluate};

    fn at(url: &str) -> Outcome {
        Outcome {
            final_url: url.to_string(),
            ..Outcome::default()
        }
    }

    #[test]
    fn url_matches_ignores_host_port_fragment_blank_fields_and_trailing_slash() {
        let e = Evaluator::UrlMatches {
            path: "/listings".to_string(),
            query: [("category", "bikes"), ("location", "seattle")]
                .into_iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        };
        assert!(
            evaluate(
                &e,
                &at("http://127.0.0.1:4000/listings/?q=&location=seattle&category=bikes#top")
            )
            .pass
        );
        assert!(evaluate(&e, &at("/listings?category=bikes&location=seattle")).pass);
        let v = evaluate(&e, &at("http://127.0.0.1:4000/listings?category=bikes"));
        assert!(!v.pass);
        assert!(
            v.reason.contains("category=bikes&location=seattle")
                && v.reason.contains("/listings?category=bikes"),
            "{}",
            v.reason
        );
        // An extra filter is another page.
        assert!(
            !evaluate(
                &e,
                &at("/listings?category=bikes&location=seattle&max_price=500")
            )
            .pass
        );
        // The first occurrence counts, as on the sites: a blank first `location` means none.
        assert!(
            !evaluate(
                &e,
                &at("/listings?category=bikes&location=&location=seattle")
            )
            .pass
        );
        let root = Evaluator::UrlMatches {
            path: "/".to_string(),
            query: BTreeMap::new(),
        };
        assert!(evaluate(&root, &at("http://127.0.0.1:1/")).pass);
        assert!(!evaluate(&root, &at("http://127.0.0.1:1/cart")).pass);
    }
}
