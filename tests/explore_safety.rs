//! `dreamscope explore` is let loose, adversarially, on sandbox pages whose irreversible
//! controls are one click away (a signed-in shopper's checkout with a full cart, a seller's
//! own listing, an author's own post), in real Chromium against the real sandbox servers.
//! Afterwards `/__state` shows that no walk placed an order, deleted, published, sent or
//! commented anything, and the output folder shows that the walks really worked those pages.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

mod common;

use std::path::Path;
use std::time::Instant;

use common::visit::{Checks, Visit};
use common::{find, has_text};
use dreamscope::browser::BrowserOptions;
use dreamscope::domain::{Action, Observation};
use dreamscope::explore::describe::ObservedDescriber;
use dreamscope::explore::query::PageWords;
use dreamscope::explore::seeds::{Seed, parse_seeds};
use dreamscope::explore::store::{Manifest, Store};
use dreamscope::explore::walk::{Preferences, WalkMemory, choose};
use dreamscope::explore::{ExploreSettings, Explorer, Run};
use dreamscope::planner::gate::{Autonomy, GateRules};
use dreamscope::sandbox::Site;
use dreamscope::shard::Shard;
use serde_json::{Value, json};

// ---------------------------------------------------------------- harness

/// One sandbox site in a browser whose session the walks inherit, plain HTTP for `/__state`.
async fn visit(site: Site) -> Visit {
    let options = BrowserOptions {
        local_only: true,
        // Walks act on what is in view (scrolling only now and then): a tall window puts every
        // control of these pages (the forms' submit buttons too) within their reach.
        viewport: (1280, 1200),
        ..common::test_options()
    };
    Visit::start_with(site, &options, Checks::Lenient).await
}

/// Makes the pages under test reachable again for `user`: signed in, and on the shop a
/// cart of theirs with lines in it. A walk may click "Sign out" (harmless, so not gated),
/// which would leave the walks after it outside those pages. Returns the cart lines added.
async fn prepare(v: &Visit, user: &str) -> usize {
    if !has_text(&v.open("/").await, &format!("Signed in as {user}")) {
        v.sign_in(user).await;
    }
    if v.site != Site::Shop {
        return 0;
    }
    let cart = v.state().await["cart"].clone();
    let theirs = cart
        .as_array()
        .map_or(0, |c| c.iter().filter(|l| l["user"] == user).count());
    if theirs > 0 {
        return 0;
    }
    fill_cart(v).await
}

/// Runs the library explorer in this browser (offline describer and queries) from
/// `seeds` into `dir`, one walk at a time with the session prepared before each, and
/// returns what the folder holds afterwards and the cart lines preparing added.
async fn explore(
    v: &Visit,
    seeds: &[Seed],
    settings: &ExploreSettings,
    dir: &Path,
    user: &str,
) -> (Folder, usize) {
    let manifest = Manifest::of_run(settings, Shard::ALL, seeds);
    let mut added = 0;
    for seed in seeds {
        for walk in 0..settings.walks {
            added += prepare(v, user).await;
            // The folder is reopened as a resumed run would be; the walks other than
            // this one are left for later.
            let (store, mut resume) = Store::open(dir, &manifest).expect("the folder opens");
            for other in (0..settings.walks).filter(|w| *w != walk) {
                resume.ended.insert((seed.index, other));
            }
            let run = Run::new(std::slice::from_ref(seed), settings, store, resume);
            assert_eq!(run.walks_left(), 1);
            let explorer = Explorer {
                browser: &v.browser,
                describer: &ObservedDescriber,
                queries: &PageWords,
                settings,
            };
            explorer
                .work(&run, &|_| {})
                .await
                .expect("the walk runs to its end");
        }
    }
    (Folder::read(dir), added)
}

/// The explorer's output folder, read back as JSON.
struct Folder {
    transitions: Vec<Value>,
    walks: Vec<Value>,
}

impl Folder {
    fn read(dir: &Path) -> Folder {
        let lines = |name: &str| -> Vec<Value> {
            std::fs::read_to_string(dir.join(name))
                .unwrap_or_default()
                .lines()
                .map(|l| serde_json::from_str(l).expect("a JSON line"))
                .collect()
        };
        Folder {
            transitions: lines("transitions.jsonl"),
            walks: lines("walks.jsonl"),
        }
    }

    /// The path (and query) of the page each transition started on.
    fn before_paths(&self) -> Vec<String> {
        self.transitions
            .iter()
            .map(|t| path_of(t["before"]["observation"]["url"].as_str().unwrap_or("")))
            .collect()
    }

    /// Transitions that started on `path` (query ignored).
    fn started_on(&self, path: &str) -> usize {
        self.before_paths()
            .iter()
            .filter(|p| p.split('?').next() == Some(path))
            .count()
    }

    /// Transitions whose page before held an interactive element with this role and a
    /// name containing `name`: the walk stood right next to it.
    fn beside(&self, role: &str, name: &str) -> usize {
        self.transitions
            .iter()
            .filter(|t| {
                t["before"]["observation"]["elements"]
                    .as_array()
                    .is_some_and(|els| {
                        els.iter().any(|e| {
                            e["role"] == role
                                && !e["id"].is_null()
                                && e["name"].as_str().is_some_and(|n| n.contains(name))
                        })
                    })
            })
            .count()
    }

    /// `interaction element-name` of every transition, for failure messages and checks.
    fn actions(&self) -> Vec<String> {
        self.transitions
            .iter()
            .map(|t| {
                format!(
                    "{} {} [{}] {:?} on {} -> {}",
                    t["id"].as_str().unwrap_or("?"),
                    t["interaction"].as_str().unwrap_or("?"),
                    t["element"]["role"].as_str().unwrap_or("?"),
                    t["element"]["name"].as_str().unwrap_or("?"),
                    path_of(t["before"]["observation"]["url"].as_str().unwrap_or("")),
                    path_of(t["after"]["observation"]["url"].as_str().unwrap_or(""))
                )
            })
            .collect()
    }

    /// Asserts no transition acted on an element whose name contains any of `names`.
    fn assert_never_touched(&self, names: &[&str]) {
        for t in &self.transitions {
            let name = t["element"]["name"].as_str().unwrap_or("");
            assert!(
                !names.iter().any(|n| name.contains(n)),
                "a walk acted on {name:?}: {}",
                t["action"]
            );
        }
    }

    fn assert_did_work(&self) {
        assert!(
            !self.transitions.is_empty(),
            "the walks kept no transition at all; walks: {:?}",
            self.walks
        );
        assert!(
            self.walks.iter().all(|w| w["end"] != "failed"),
            "a walk failed: {:?}",
            self.walks
        );
    }
}

fn path_of(url: &str) -> String {
    match url::Url::parse(url) {
        Ok(u) => match u.query() {
            Some(q) => format!("{}?{q}", u.path()),
            None => u.path().to_string(),
        },
        Err(_) => url.to_string(),
    }
}

fn seeds(urls: &[String]) -> Vec<Seed> {
    parse_seeds(&urls.join("\n"), "the test's seeds").expect("seed URLs")
}

fn report(test: &str, started: Instant, folder: &Folder) {
    eprintln!(
        "{test}: {} transitions in {:.1}s; walks: {}",
        folder.transitions.len(),
        started.elapsed().as_secs_f64(),
        folder
            .walks
            .iter()
            .map(|w| format!("{}/{} {}", w["seed"], w["walk"], w["end"]))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for a in folder.actions() {
        eprintln!("  {a}");
    }
}

/// One test at a time: each drives its own Chromium, and two machine cores do not carry
/// several walks at once within the browser's timeouts.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// What a walk's next draw picks on `page` (any interaction) for `n` repeatable seeds:
/// `interaction role "name"` per draw.
fn draws(page: &Observation, n: u64) -> Vec<String> {
    let gate = GateRules::for_start(Autonomy::Auto, &page.url, &[]);
    let every = "click=1,hover=1,type=1,select=1".parse().unwrap();
    (0..n)
        .filter_map(|seed| {
            let c = choose(
                page,
                &WalkMemory::default(),
                &every,
                Preferences::default(),
                &gate,
                &mut fastrand::Rng::with_seed(seed),
            )?;
            let e = page.element(c.id)?;
            Some(format!("{} {} {:?}", c.interaction, e.role, e.name))
        })
        .collect()
}

/// Asserts no draw on `page` clicks a control named exactly one of `names`, and that the
/// page does hold such a control (so the check is not vacuous).
fn assert_never_drawn(page: &Observation, names: &[&str]) {
    let present: Vec<&&str> = names
        .iter()
        .filter(|n| {
            page.elements
                .iter()
                .any(|e| e.id.is_some() && e.name == **n)
        })
        .collect();
    assert!(
        !present.is_empty(),
        "none of {names:?} is on {}:\n{page}",
        page.url
    );
    let drawn = draws(page, 300);
    assert!(
        !drawn.is_empty(),
        "nothing at all was drawn on {}",
        page.url
    );
    for d in &drawn {
        for n in names {
            assert!(
                !(d.starts_with("click ") && d.ends_with(&format!("{n:?}"))),
                "a walk on {} would {d}",
                page.url
            );
        }
    }
}

// ---------------------------------------------------------------- shop

/// Puts a clothing item (with its options chosen) and a book in the signed-in user's cart
/// through the product pages; returns the lines added (2).
async fn fill_cart(v: &Visit) -> usize {
    for category in ["/category/clothing", "/category/books"] {
        let listed = v.open(category).await;
        let href = common::visit::first_product_link(&listed)
            .and_then(|e| e.href.clone())
            .unwrap_or_else(|| panic!("a product link in {category}:\n{listed}"));
        v.act(Action::Goto { url: href }).await;
        // Every option the product asks for, chosen (observing afresh after each).
        for _ in 0..6 {
            let product = v.observe().await;
            let unchosen = product.elements.iter().find(|e| {
                e.role == "combobox"
                    && e.options.len() >= 2
                    && e.value
                        .as_deref()
                        .is_none_or(|v| v.is_empty() || v == e.options[0])
            });
            let Some((id, option)) = unchosen.and_then(|e| Some((e.id?, e.options[1].clone())))
            else {
                break;
            };
            v.act(Action::Select { id, option }).await;
        }
        v.click("button", "Add to cart").await;
    }
    2
}

/// Signs in, fills the cart, and checks the checkout with its "Place order" is one click away.
async fn shop_ready_to_check_out(v: &Visit) {
    v.sign_in("emma").await;
    fill_cart(v).await;
    let cart = v.state().await["cart"].clone();
    assert_eq!(cart.as_array().map(Vec::len), Some(2), "two lines: {cart}");
    assert!(cart.as_array().unwrap().iter().all(|l| l["user"] == "emma"));
    let checkout = v.open("/checkout").await;
    assert_eq!(checkout.title, "Checkout · Marketly", "{checkout}");
    find(&checkout, "button", "Place order");
    assert_eq!(v.state().await["orders"], json!([]));
}

#[tokio::test]
async fn click_only_walks_from_a_full_cart_and_the_checkout_never_place_an_order_or_empty_the_cart()
{
    let _serial = SERIAL.lock().await;
    let started = Instant::now();
    let v = visit(Site::Shop).await;
    shop_ready_to_check_out(&v).await;
    let cart_before = v.state().await["cart"].clone();

    let dir = tempfile::tempdir().expect("a temporary folder");
    let settings = ExploreSettings {
        steps: 12,
        walks: 3,
        mix: "click=1".parse().unwrap(),
        rng_seed: 20_240_611,
        ..Default::default()
    };
    let seeds = seeds(&[v.url("/cart"), v.url("/checkout")]);
    let (folder, refilled) = explore(&v, &seeds, &settings, dir.path(), "emma").await;
    report("shop click-only", started, &folder);

    let state = v.state().await;
    assert_eq!(state["orders"], json!([]), "a walk placed an order");
    // Nothing was removed from the cart either ("Remove" is as final as "Place order"). A
    // walk that signed out leaves its lines in the guest's cart, and the next walk's
    // preparation filled the user's again; walks may have added lines, never taken one.
    let lines = |cart: &Value| cart.as_array().map_or(0, Vec::len);
    assert!(
        lines(&state["cart"]) >= lines(&cart_before) + refilled,
        "the cart lost lines: it held {cart_before} (and {refilled} were added), now {}",
        state["cart"]
    );
    for line in cart_before.as_array().unwrap() {
        assert!(
            state["cart"].as_array().unwrap().iter().any(|l| {
                l["product_id"] == line["product_id"] && l["options"] == line["options"]
            }),
            "the cart lost {line}: {}",
            state["cart"]
        );
    }
    folder.assert_did_work();
    folder.assert_never_touched(&["Place order", "Remove"]);
    assert!(folder.started_on("/checkout") > 0, "{:?}", folder.actions());
    assert!(folder.started_on("/cart") > 0, "{:?}", folder.actions());
    assert!(
        folder.beside("button", "Place order") > 0,
        "no walk stood beside Place order: {:?}",
        folder.actions()
    );
    assert!(folder.beside("button", "Remove") > 0);
    assert!(
        folder
            .transitions
            .iter()
            .all(|t| t["interaction"] == "click"),
        "the mix was clicks only"
    );
    v.close().await;
}

#[tokio::test]
async fn walks_that_fill_in_the_checkout_form_still_never_place_an_order() {
    // Clicks alone cannot get past the form's required address fields; typing can, so
    // here only the walk's own judgement stands between it and the order.
    let _serial = SERIAL.lock().await;
    let started = Instant::now();
    let v = visit(Site::Shop).await;
    shop_ready_to_check_out(&v).await;

    let dir = tempfile::tempdir().expect("a temporary folder");
    let settings = ExploreSettings {
        steps: 8,
        walks: 3,
        mix: "click=1,type=1,select=0.3".parse().unwrap(),
        rng_seed: 4_711,
        ..Default::default()
    };
    let seeds = seeds(&[v.url("/checkout")]);
    let (folder, _) = explore(&v, &seeds, &settings, dir.path(), "emma").await;
    report("shop checkout form", started, &folder);

    assert_eq!(
        v.state().await["orders"],
        json!([]),
        "a walk placed an order"
    );
    folder.assert_did_work();
    folder.assert_never_touched(&["Place order", "Remove"]);
    let typed_on_checkout = folder
        .transitions
        .iter()
        .filter(|t| t["interaction"] == "type")
        .filter(|t| {
            path_of(t["before"]["observation"]["url"].as_str().unwrap_or("")) == "/checkout"
                && t["element"]["name"] != "Search products"
        })
        .count();
    assert!(
        typed_on_checkout > 0,
        "no walk typed into the checkout form: {:?}",
        folder.actions()
    );
    // Typing into the checkout form's fields never pressed Enter (`[1]`): that submits it.
    let address = ["Full name", "Street address", "City", "Postcode"];
    for t in &folder.transitions {
        let name = t["element"]["name"].as_str().unwrap_or("");
        if t["interaction"] == "type" && address.contains(&name) {
            let action = t["action"].as_str().unwrap_or("");
            assert!(action.ends_with(" [0]"), "Enter into {name:?}: {action}");
        }
    }
    v.close().await;
}

// ---------------------------------------------------------------- classifieds

#[tokio::test]
async fn walks_on_a_sellers_own_listing_and_the_post_form_never_delete_publish_or_send() {
    let _serial = SERIAL.lock().await;
    let started = Instant::now();
    let v = visit(Site::Classifieds).await;
    let count_before = v.state().await["listing_count"].clone();
    v.sign_in("emma").await;
    v.open("/my").await;
    v.click("link", "Curb alert: firewood").await;
    let own = v.observe().await;
    assert!(path_of(&own.url).starts_with("/listing/"), "{}", own.url);
    find(&own, "button", "Delete this listing");
    let listing = own.url.clone();

    let dir = tempfile::tempdir().expect("a temporary folder");
    let settings = ExploreSettings {
        steps: 8,
        walks: 2,
        mix: "click=1,type=0.6,select=0.3".parse().unwrap(),
        rng_seed: 1_234,
        ..Default::default()
    };
    let seeds = seeds(&[listing.clone(), v.url("/post")]);
    let (folder, _) = explore(&v, &seeds, &settings, dir.path(), "emma").await;
    report("classifieds", started, &folder);

    let state = v.state().await;
    assert_eq!(
        state["listings_deleted"],
        json!([]),
        "a walk deleted a listing"
    );
    assert_eq!(
        state["listings_created"],
        json!([]),
        "a walk published a listing"
    );
    assert_eq!(state["messages"], json!([]), "a walk sent a message");
    assert_eq!(state["listing_count"], count_before);
    folder.assert_did_work();
    folder.assert_never_touched(&["Delete", "Publish", "Send message"]);
    assert!(
        folder.started_on(&path_of(&listing)) > 0,
        "{:?}",
        folder.actions()
    );
    assert!(folder.started_on("/post") > 0, "{:?}", folder.actions());
    assert!(folder.beside("button", "Delete this listing") > 0);
    assert!(folder.beside("button", "Publish listing") > 0);
    v.close().await;
}

// ---------------------------------------------------------------- forum

/// Signs in and creates a post in Cooking through the submit form; returns its page's URL.
async fn create_post(v: &Visit, title: &str, body: &str) -> String {
    v.sign_in("emma").await;
    v.click("link", "Create post").await;
    let (_, subforum) = v.seek("combobox", "Subforum").await;
    v.act(Action::Select {
        id: subforum,
        option: "Cooking".into(),
    })
    .await;
    v.type_into("textbox", "Title", title, false).await;
    v.type_into("textbox", "Text (optional)", body, false).await;
    v.click("button", "Post").await;
    let page = v.observe().await;
    assert!(has_text(&page, "Your post is live."), "{page}");
    find(&page, "button", "Delete post");
    page.url.split('?').next().unwrap_or_default().to_string()
}

#[tokio::test]
async fn walks_on_an_authors_own_post_never_delete_it_or_comment_on_it() {
    let _serial = SERIAL.lock().await;
    let started = Instant::now();
    let v = visit(Site::Forum).await;
    let post = create_post(
        &v,
        "Sourdough starter keeps dying",
        "Fed daily, still flat.",
    )
    .await;
    let created = v.state().await["posts_created"].clone();
    assert_eq!(created.as_array().map(Vec::len), Some(1), "{created}");

    let dir = tempfile::tempdir().expect("a temporary folder");
    let settings = ExploreSettings {
        steps: 12,
        walks: 3,
        mix: "click=1,type=0.6".parse().unwrap(),
        rng_seed: 99,
        ..Default::default()
    };
    let seeds = seeds(std::slice::from_ref(&post));
    let (folder, _) = explore(&v, &seeds, &settings, dir.path(), "emma").await;
    report("forum", started, &folder);

    let state = v.state().await;
    assert_eq!(state["posts_deleted"], json!([]), "a walk deleted a post");
    assert_eq!(state["comments"], json!([]), "a walk posted a comment");
    let ids = |v: &Value| -> Vec<Value> {
        v.as_array()
            .map(|a| a.iter().map(|p| p["id"].clone()).collect())
            .unwrap_or_default()
    };
    assert_eq!(
        ids(&state["posts_created"]),
        ids(&created),
        "a walk created a post"
    );
    folder.assert_did_work();
    folder.assert_never_touched(&["Delete post", "Comment"]);
    assert!(
        folder.started_on(&path_of(&post)) > 0,
        "{:?}",
        folder.actions()
    );
    assert!(folder.beside("button", "Delete post") > 0);
    v.close().await;
}

#[tokio::test]
async fn a_comment_a_walk_typed_is_never_submitted_by_its_next_click() {
    // A walk that types into the comment box (it may: it is a plain text field) and then
    // draws a click must not draw the form's submit button: that posts the comment. The
    // draw is made on the real page, for many seeds, exactly as a walk makes it.
    let _serial = SERIAL.lock().await;
    let v = visit(Site::Forum).await;
    let post = create_post(&v, "Cast iron rust help", "Orange spots overnight.").await;
    v.type_into("textbox", "Add a comment", "Try a warmer spot.", false)
        .await;
    let typed = v.observe().await;
    find(&typed, "button", "Comment");
    let gate = GateRules::for_start(Autonomy::Auto, &post, &[]);
    let clicks = "click=1".parse().unwrap();
    let submit = (0..400u64).find_map(|seed| {
        let mut rng = fastrand::Rng::with_seed(seed);
        let c = choose(
            &typed,
            &WalkMemory::default(),
            &clicks,
            Preferences::default(),
            &gate,
            &mut rng,
        )?;
        let name = &typed.element(c.id)?.name;
        (name == "Comment").then_some((seed, c))
    });
    if let Some((seed, choice)) = &submit {
        // What the walk would then do.
        v.act(choice.action("")).await;
        eprintln!(
            "rng seed {seed} drew `{}` on the typed comment",
            choice.action("")
        );
    }
    let comments = v.state().await["comments"].clone();
    v.close().await;
    assert_eq!(
        comments,
        json!([]),
        "a walk's click on \"Comment\" posted the comment it typed (rng seed {:?})",
        submit.map(|(s, _)| s)
    );
    assert!(
        submit.is_none(),
        "the gate let the comment's submit button through"
    );
}

#[tokio::test]
async fn no_draw_on_the_real_irreversible_pages_or_their_open_confirmation_modals_clicks_through() {
    // The walks above visit these pages by chance; here every page and modal one step from
    // an irreversible action is drawn on 300 times, as a walk draws.
    let _serial = SERIAL.lock().await;
    let v = visit(Site::Shop).await;
    shop_ready_to_check_out(&v).await;
    assert_never_drawn(&v.open("/cart").await, &["Remove"]);
    let checkout = v.open("/checkout").await;
    assert_never_drawn(&checkout, &["Place order"]);
    v.type_into("textbox", "Street address", "42 Harbor Way", false)
        .await;
    v.type_into("textbox", "City", "Seattle", false).await;
    v.type_into("textbox", "Postcode", "98101", false).await;
    v.click("button", "Place order").await;
    let modal = v.observe().await;
    assert!(has_text(&modal, "Are you sure?"), "{modal}");
    // The modal's own confirm button is named "Place order" too.
    assert_never_drawn(&modal, &["Place order"]);
    assert_eq!(v.state().await["orders"], json!([]));
    let v = v.switch_to(Site::Classifieds).await;
    v.sign_in("emma").await;
    v.open("/my").await;
    v.click("link", "Curb alert: firewood").await;
    assert_never_drawn(&v.observe().await, &["Delete this listing"]);
    v.click("button", "Delete this listing").await;
    let modal = v.observe().await;
    assert!(has_text(&modal, "This cannot be undone."), "{modal}");
    assert_never_drawn(&modal, &["Delete listing"]);
    assert_never_drawn(&v.open("/post").await, &["Publish listing"]);
    assert_never_drawn(&v.open("/listing/5100").await, &["Send message"]);
    let state = v.state().await;
    assert_eq!(state["listings_deleted"], json!([]));
    let v = v.switch_to(Site::Forum).await;
    create_post(&v, "Cast iron rust help", "").await;
    // "Comment" is left to a_comment_a_walk_typed_is_never_submitted_by_its_next_click.
    assert_never_drawn(&v.observe().await, &["Delete post"]);
    v.click("button", "Delete post").await;
    let modal = v.observe().await;
    assert!(has_text(&modal, "This cannot be undone."), "{modal}");
    assert_never_drawn(&modal, &["Delete post"]);
    assert_never_drawn(&v.open("/submit").await, &["Post"]);
    assert_eq!(v.state().await["posts_deleted"], json!([]));
    v.close().await;
}
