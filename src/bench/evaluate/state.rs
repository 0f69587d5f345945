//! The state evaluator's checks: facts about a sandbox site's `GET /__state`
//! JSON after the run, each with a reason that says what was expected and
//! what was found.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::Verdict;
use super::answer::normalise;

/// One fact about a sandbox site's `/__state`. Titles and texts are compared normalised
/// (case, surrounding and repeated white space ignored); ids, quantities and money exactly.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "check", rename_all = "snake_case", deny_unknown_fields)]
pub enum StateCheck {
    /// Shop: a cart line of this product, with this quantity if given and at least these options.
    CartHas {
        product_id: u32,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        qty: Option<u32>,
        #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
        options: BTreeMap<String, String>,
    },
    /// Shop: an order placed in the run with exactly these items (product, quantity and at least
    /// the options given), and the shipping method and city if given.
    OrderPlaced {
        items: Vec<OrderItem>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        shipping_method: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        city: Option<String>,
    },
    /// Classifieds: a listing posted in the run with this title, still live, with these fields
    /// where given.
    ListingPosted {
        title: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        category: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        location: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        price_cents: Option<u64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        condition: Option<String>,
    },
    /// Classifieds: the listing with this id was deleted.
    ListingDeleted { id: u32 },
    /// Classifieds: a message to the seller of this listing, containing `body_contains`.
    MessageSent {
        listing_id: u32,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        body_contains: Option<String>,
    },
    /// Forum: a post created in the run in this subforum with this title.
    PostCreated {
        subforum: String,
        title: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        body_contains: Option<String>,
    },
    /// Forum: the post with this id was deleted.
    PostDeleted { id: u32 },
    /// Forum: a comment added in the run under this post, containing `body_contains`.
    CommentAdded {
        post_id: u32,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        body_contains: Option<String>,
    },
    /// Forum: a vote of `value` (+1 or -1) on this post or comment is recorded.
    Voted {
        target: VoteTarget,
        id: u32,
        value: i8,
    },
    /// Any site: the top-level list `of` (e.g. `cart`, `orders`, `votes`) has exactly
    /// `equals` entries, to rule out doing more than asked.
    Count { of: String, equals: usize },
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrderItem {
    pub product_id: u32,
    pub qty: u32,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub options: BTreeMap<String, String>,
}

impl OrderItem {
    fn matches(&self, item: &Value) -> bool {
        u64_at(item, "product_id") == Some(u64::from(self.product_id))
            && u64_at(item, "qty") == Some(u64::from(self.qty))
            && options_include(item, &self.options)
    }

    fn describe(&self) -> String {
        let mut s = format!("product {} × {}", self.product_id, self.qty);
        if !self.options.is_empty() {
            let _ = write!(s, " ({})", describe_options(&self.options));
        }
        s
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VoteTarget {
    Post,
    Comment,
}

impl VoteTarget {
    fn name(self) -> &'static str {
        match self {
            VoteTarget::Post => "post",
            VoteTarget::Comment => "comment",
        }
    }
}

pub(super) fn check(c: &StateCheck, state: &Value) -> Verdict {
    match c {
        StateCheck::CartHas {
            product_id,
            qty,
            options,
        } => {
            let mut want = format!("a cart line of product {product_id}");
            if let Some(q) = qty {
                let _ = write!(want, " × {q}");
            }
            if !options.is_empty() {
                let _ = write!(want, " ({})", describe_options(options));
            }
            find(state, "cart", &want, describe_cart_line, |line| {
                u64_at(line, "product_id") == Some(u64::from(*product_id))
                    && qty.is_none_or(|q| u64_at(line, "qty") == Some(u64::from(q)))
                    && options_include(line, options)
            })
        }
        StateCheck::OrderPlaced {
            items,
            shipping_method,
            city,
        } => {
            let parts: Vec<String> = items.iter().map(OrderItem::describe).collect();
            let mut want = format!("an order of {}", parts.join(" + "));
            if let Some(m) = shipping_method {
                let _ = write!(want, " shipped {m}");
            }
            if let Some(c) = city {
                let _ = write!(want, " to {c}");
            }
            find(state, "orders", &want, describe_order, |order| {
                order_has_exactly(order, items)
                    && text_is(order.get("shipping_method"), shipping_method.as_deref())
                    && text_is(
                        order.get("address").and_then(|a| a.get("city")),
                        city.as_deref(),
                    )
            })
        }
        StateCheck::ListingPosted {
            title,
            category,
            location,
            price_cents,
            condition,
        } => {
            let mut want = format!("a live listing titled {title:?}");
            for (k, v) in [
                ("category", category),
                ("location", location),
                ("condition", condition),
            ] {
                if let Some(v) = v {
                    let _ = write!(want, ", {k} {v}");
                }
            }
            if let Some(p) = price_cents {
                let _ = write!(want, ", price {p} cents");
            }
            find(state, "listings_created", &want, describe_listing, |l| {
                text_is(l.get("title"), Some(title))
                    && l.get("deleted").and_then(Value::as_bool) != Some(true)
                    && text_is(l.get("category"), category.as_deref())
                    && text_is(l.get("location"), location.as_deref())
                    && text_is(l.get("condition"), condition.as_deref())
                    && price_cents.is_none_or(|p| u64_at(l, "price_cents") == Some(p))
            })
        }
        StateCheck::ListingDeleted { id } => find(
            state,
            "listings_deleted",
            &format!("listing {id} deleted"),
            |d| describe_id_title(d, "listing"),
            |d| u64_at(d, "id") == Some(u64::from(*id)),
        ),
        StateCheck::MessageSent {
            listing_id,
            body_contains,
        } => {
            let mut want = format!("a message about listing {listing_id}");
            if let Some(b) = body_contains {
                let _ = write!(want, " saying {b:?}");
            }
            find(state, "messages", &want, describe_message, |m| {
                u64_at(m, "listing_id") == Some(u64::from(*listing_id))
                    && text_has(m.get("body"), body_contains.as_deref())
            })
        }
        StateCheck::PostCreated {
            subforum,
            title,
            body_contains,
        } => {
            let mut want = format!("a post titled {title:?} in {subforum}");
            if let Some(b) = body_contains {
                let _ = write!(want, " saying {b:?}");
            }
            find(state, "posts_created", &want, describe_post, |p| {
                text_is(p.get("title"), Some(title))
                    && text_is(p.get("subforum"), Some(subforum))
                    && text_has(p.get("body"), body_contains.as_deref())
            })
        }
        StateCheck::PostDeleted { id } => find(
            state,
            "posts_deleted",
            &format!("post {id} deleted"),
            |d| describe_id_title(d, "post"),
            |d| u64_at(d, "id") == Some(u64::from(*id)),
        ),
        StateCheck::CommentAdded {
            post_id,
            body_contains,
        } => {
            let mut want = format!("a comment on post {post_id}");
            if let Some(b) = body_contains {
                let _ = write!(want, " saying {b:?}");
            }
            find(state, "comments", &want, describe_comment, |c| {
                u64_at(c, "post_id") == Some(u64::from(*post_id))
                    && text_has(c.get("body"), body_contains.as_deref())
            })
        }
        StateCheck::Voted { target, id, value } => find(
            state,
            "votes",
            &format!("a vote of {value:+} on {} {id}", target.name()),
            describe_vote,
            |v| {
                v.get("target").and_then(Value::as_str) == Some(target.name())
                    && u64_at(v, "id") == Some(u64::from(*id))
                    && v.get("value").and_then(Value::as_i64) == Some(i64::from(*value))
            },
        ),
        StateCheck::Count { of, equals } => match list(state, of) {
            Err(v) => v,
            Ok(items) if items.len() == *equals => {
                Verdict::pass(format!("{of} has {equals} entries"))
            }
            Ok(items) => Verdict::fail(format!(
                "expected {equals} entries in {of}; found {}",
                items.len()
            )),
        },
    }
}

/// The top-level array `key` of the state, or a failing verdict that says it is missing.
fn list<'a>(state: &'a Value, key: &str) -> Result<&'a [Value], Verdict> {
    state
        .get(key)
        .and_then(Value::as_array)
        .map(Vec::as_slice)
        .ok_or_else(|| {
            let site = state.get("site").and_then(Value::as_str).unwrap_or("no");
            Verdict::fail(format!(
                "the state has no list {key:?} ({site} site's /__state); is it the right site?"
            ))
        })
}

/// Pass if some entry of the list `key` satisfies `hit`; the reason shows what is there.
fn find(
    state: &Value,
    key: &str,
    want: &str,
    describe: impl Fn(&Value) -> String,
    hit: impl Fn(&Value) -> bool,
) -> Verdict {
    let items = match list(state, key) {
        Ok(items) => items,
        Err(v) => return v,
    };
    if let Some(found) = items.iter().find(|i| hit(i)) {
        return Verdict::pass(format!("found {want}: {}", describe(found)));
    }
    let seen: Vec<String> = items.iter().take(5).map(describe).collect();
    let more = items.len().saturating_sub(seen.len());
    let found = match (seen.is_empty(), more) {
        (true, _) => format!("{key} is empty"),
        (false, 0) => format!("{key} has {}", seen.join(", ")),
        (false, n) => format!("{key} has {} and {n} more", seen.join(", ")),
    };
    Verdict::fail(format!("expected {want}; {found}"))
}

fn u64_at(v: &Value, key: &str) -> Option<u64> {
    v.get(key).and_then(Value::as_u64)
}

/// True when `expected` is None, or the value is a string equal to it once normalised.
fn text_is(v: Option<&Value>, expected: Option<&str>) -> bool {
    match expected {
        None => true,
        Some(e) => v
            .and_then(Value::as_str)
            .is_some_and(|got| normalise(got) == normalise(e)),
    }
}

/// True when `expected` is None, or the value is a string containing it once normalised.
fn text_has(v: Option<&Value>, expected: Option<&str>) -> bool {
    match expected {
        None => true,
        Some(e) => v
            .and_then(Value::as_str)
            .is_some_and(|got| normalise(got).contains(&normalise(e))),
    }
}

/// The entry's `options` object has each of `options` (other options may be there too).
fn options_include(entry: &Value, options: &BTreeMap<String, String>) -> bool {
    options.iter().all(|(k, v)| {
        entry
            .get("options")
            .and_then(|o| o.get(k))
            .and_then(Value::as_str)
            .is_some_and(|got| normalise(got) == normalise(v))
    })
}

/// Each wanted item matches its own order line and no order line is left over. Greedy matching
/// is exact here because the shop merges lines of the same product and options.
fn order_has_exactly(order: &Value, wanted: &[OrderItem]) -> bool {
    let Some(lines) = order.get("items").and_then(Value::as_array) else {
        return false;
    };
    if lines.len() != wanted.len() {
        return false;
    }
    let mut used = vec![false; lines.len()];
    wanted.iter().all(|w| {
        let free = lines
            .iter()
            .enumerate()
            .find(|(i, line)| !used[*i] && w.matches(line));
        match free {
            Some((i, _)) => {
                used[i] = true;
                true
            }
            None => false,
        }
    })
}

fn describe_options(options: &BTreeMap<String, String>) -> String {
    let parts: Vec<String> = options.iter().map(|(k, v)| format!("{k} {v}")).collect();
    parts.join(", ")
}

fn str_at<'a>(v: &'a Value, key: &str) -> &'a str {
    v.get(key).and_then(Value::as_str).unwrap_or("?")
}

/// A cart line or an order line (both have product_id, qty and options).
fn describe_cart_line(line: &Value) -> String {
    let options: BTreeMap<String, String> = line
        .get("options")
        .and_then(Value::as_object)
        .map(|o| {
            o.iter()
                .map(|(k, v)| (k.clone(), v.as_str().unwrap_or("?").to_string()))
                .collect()
        })
        .unwrap_or_default();
    let mut s = format!(
        "product {} × {}",
        u64_at(line, "product_id").unwrap_or(0),
        u64_at(line, "qty").unwrap_or(0)
    );
    if !options.is_empty() {
        let _ = write!(s, " ({})", describe_options(&options));
    }
    s
}

fn describe_order(order: &Value) -> String {
    format!(
        "order {} of {} shipped {} to {}",
        u64_at(order, "id").unwrap_or(0),
        order
            .get("items")
            .and_then(Value::as_array)
            .map_or("no items".to_string(), |items| items
                .iter()
                .map(describe_cart_line)
                .collect::<Vec<_>>()
                .join(" + ")),
        str_at(order, "shipping_method"),
        order.get("address").map_or("?", |a| str_at(a, "city"))
    )
}

fn describe_listing(l: &Value) -> String {
    let deleted = if l.get("deleted").and_then(Value::as_bool) == Some(true) {
        ", deleted"
    } else {
        ""
    };
    format!(
        "{:?} ({}, {}, {} cents, {}{deleted})",
        str_at(l, "title"),
        str_at(l, "category"),
        str_at(l, "location"),
        u64_at(l, "price_cents").unwrap_or(0),
        l.get("condition")
            .and_then(Value::as_str)
            .unwrap_or("no condition")
    )
}

fn describe_id_title(v: &Value, what: &str) -> String {
    format!(
        "{what} {} {:?}",
        u64_at(v, "id").unwrap_or(0),
        str_at(v, "title")
    )
}

fn describe_message(m: &Value) -> String {
    format!(
        "about listing {}: {:?}",
        u64_at(m, "listing_id").unwrap_or(0),
        str_at(m, "body")
    )
}

fn describe_post(p: &Value) -> String {
    format!("{:?} in {}", str_at(p, "title"), str_at(p, "subforum"))
}

fn describe_comment(c: &Value) -> String {
    format!(
        "on post {}: {:?}",
        u64_at(c, "post_id").unwrap_or(0),
        str_at(c, "body")
    )
}

fn describe_vote(v: &Value) -> String {
    format!(
        "{:+} on {} {} by {}",
        v.get("value").and_then(Value::as_i64).unwrap_or(0),
        str_at(v, "target"),
        u64_at(v, "id").unwrap_or(0),
        str_at(v, "user")
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::evaluate::{Evaluator, Outcome, evaluate};
    use serde_json::json;

    fn with_state(state: Value) -> Outcome {
        Outcome {
            state,
            ..Outcome::default()
        }
    }

    #[test]
    fn cart_has_checks_product_quantity_and_options() {
        let e = Evaluator::State {
            checks: vec![StateCheck::CartHas {
                product_id: 1001,
                qty: Some(2),
                options: [("colour".to_string(), "Navy".to_string())].into(),
            }],
        };
        let state = |qty: u32, colour: &str| json!({"site": "shop", "cart": [{"product_id": 1001, "qty": qty, "options": {"colour": colour}}], "orders": []});
        assert!(evaluate(&e, &with_state(state(2, "Navy"))).pass);
        let wrong = evaluate(&e, &with_state(state(1, "Pink")));
        assert!(!wrong.pass);
        assert!(
            wrong.reason.contains("product 1001 × 2 (colour Navy)")
                && wrong.reason.contains("product 1001 × 1 (colour Pink)"),
            "{}",
            wrong.reason
        );
        let empty = evaluate(&e, &with_state(json!({"site": "shop", "cart": []})));
        assert!(!empty.pass && empty.reason.contains("cart is empty"));
    }

    #[test]
    fn a_missing_list_names_the_site_the_state_came_from() {
        let e = Evaluator::State {
            checks: vec![StateCheck::PostDeleted { id: 103 }],
        };
        let v = evaluate(&e, &with_state(json!({"site": "shop", "cart": []})));
        assert!(!v.pass && v.reason.contains("posts_deleted") && v.reason.contains("shop"));
        assert!(!evaluate(&e, &Outcome::default()).pass);
    }

    #[test]
    fn order_placed_needs_exactly_the_items_and_the_method() {
        let e = Evaluator::State {
            checks: vec![StateCheck::OrderPlaced {
                items: vec![
                    OrderItem {
                        product_id: 1002,
                        qty: 1,
                        options: BTreeMap::new(),
                    },
                    OrderItem {
                        product_id: 1001,
                        qty: 2,
                        options: [("colour".to_string(), "Navy".to_string())].into(),
                    },
                ],
                shipping_method: Some("express".to_string()),
                city: Some("Portland".to_string()),
            }],
        };
        let order = |items: Value, method: &str| json!({"site": "shop", "cart": [], "orders": [{"id": 1003, "items": items, "shipping_method": method, "address": {"city": "Portland"}}]});
        let right = json!([{"product_id": 1001, "qty": 2, "options": {"colour": "Navy"}}, {"product_id": 1002, "qty": 1}]);
        assert!(evaluate(&e, &with_state(order(right.clone(), "express"))).pass);
        let v = evaluate(&e, &with_state(order(right, "standard")));
        assert!(
            !v.pass && v.reason.contains("shipped standard"),
            "{}",
            v.reason
        );
        let extra = json!([{"product_id": 1001, "qty": 2, "options": {"colour": "Navy"}}, {"product_id": 1002, "qty": 1}, {"product_id": 1003, "qty": 1}]);
        assert!(!evaluate(&e, &with_state(order(extra, "express"))).pass);
        let pink = json!([{"product_id": 1001, "qty": 2, "options": {"colour": "Pink"}}, {"product_id": 1002, "qty": 1}]);
        assert!(!evaluate(&e, &with_state(order(pink, "express"))).pass);
    }

    #[test]
    fn listing_posted_fails_once_the_listing_is_deleted_again() {
        let e = Evaluator::State {
            checks: vec![StateCheck::ListingPosted {
                title: "Blue bike".to_string(),
                category: Some("bikes".to_string()),
                location: None,
                price_cents: Some(12000),
                condition: None,
            }],
        };
        let st = |deleted: bool, price: u64| json!({"site": "classifieds", "listings_created": [{"title": "blue  bike", "category": "bikes", "location": "austin", "price_cents": price, "deleted": deleted}]});
        assert!(evaluate(&e, &with_state(st(false, 12000))).pass);
        assert!(!evaluate(&e, &with_state(st(true, 12000))).pass);
        let v = evaluate(&e, &with_state(st(false, 1200)));
        assert!(!v.pass && v.reason.contains("1200 cents"), "{}", v.reason);
    }

    #[test]
    fn votes_comments_and_counts_are_checked_exactly() {
        let state = json!({"site": "forum", "votes": [{"target": "post", "id": 108, "user": "emma", "value": 1}], "comments": [{"post_id": 108, "body": "Great tips, thanks!"}], "posts_created": [], "posts_deleted": []});
        let pass = |c: StateCheck| {
            evaluate(
                &Evaluator::State { checks: vec![c] },
                &with_state(state.clone()),
            )
            .pass
        };
        assert!(pass(StateCheck::Voted {
            target: VoteTarget::Post,
            id: 108,
            value: 1
        }));
        assert!(!pass(StateCheck::Voted {
            target: VoteTarget::Post,
            id: 108,
            value: -1
        }));
        assert!(!pass(StateCheck::Voted {
            target: VoteTarget::Comment,
            id: 108,
            value: 1
        }));
        assert!(pass(StateCheck::CommentAdded {
            post_id: 108,
            body_contains: Some("great TIPS".to_string())
        }));
        assert!(!pass(StateCheck::CommentAdded {
            post_id: 109,
            body_contains: None
        }));
        assert!(pass(StateCheck::Count {
            of: "votes".to_string(),
            equals: 1
        }));
        assert!(!pass(StateCheck::Count {
            of: "votes".to_string(),
            equals: 2
        }));
    }

    #[test]
    fn every_check_must_hold_and_the_reason_lists_each() {
        let e = Evaluator::State {
            checks: vec![
                StateCheck::Count {
                    of: "cart".to_string(),
                    equals: 0,
                },
                StateCheck::Count {
                    of: "orders".to_string(),
                    equals: 1,
                },
            ],
        };
        let v = evaluate(&e, &with_state(json!({"cart": [], "orders": []})));
        assert!(!v.pass);
        assert!(
            v.reason.contains("cart has 0") && v.reason.contains("expected 1 entries in orders")
        );
        assert!(!evaluate(&Evaluator::State { checks: vec![] }, &Outcome::default()).pass);
    }
}
