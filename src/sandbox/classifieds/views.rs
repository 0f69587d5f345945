//! The classifieds' HTML.

use super::Filters;
use super::data::{CATEGORIES, Category, LOCATIONS, Listing, location_name};
use crate::sandbox::layout::{Esc, Pager, html, money, notice, options, query};
use crate::sandbox::suggest;
use crate::sandbox::web::{Visitor, account_links};

pub fn header(visitor: &Visitor) -> String {
    let mut out = String::from(
        r#"<nav class="main-nav" aria-label="Main"><div class="menu"><button type="button" class="menu-button" aria-haspopup="true" aria-expanded="false">Categories ▾</button><ul class="menu-list">"#,
    );
    for c in CATEGORIES {
        html!(
            out,
            r#"<li><a href="/listings?category={}">{}</a></li>"#,
            c.slug,
            Esc(c.name)
        );
    }
    out.push_str(r#"</ul></div><a href="/listings">All listings</a><a href="/post">Post a listing</a></nav>"#);
    let mine = if visitor.user.is_some() {
        r#"<a href="/my">My listings</a>"#
    } else {
        ""
    };
    out.push_str(&account_links(visitor, mine));
    out
}

pub fn price(cents: u64, cat: &Category) -> String {
    if cents == 0 {
        return "Free".to_string();
    }
    let m = money(cents);
    let m = m.strip_suffix(".00").unwrap_or(&m).to_string();
    format!("{m}{}", cat.per)
}

fn row(l: &Listing) -> String {
    let cat = l.category();
    let img = if l.image_url.is_empty() {
        r#"<div class="muted" style="width:120px;height:90px;display:flex;align-items:center;justify-content:center;background:#eee;border-radius:6px">No photo</div>"#.to_string()
    } else {
        format!(
            r#"<img src="{}" alt="" width="120" height="90">"#,
            Esc(&l.image_url)
        )
    };
    format!(
        r#"<article class="listing-row">{img}<div><a class="title" href="/listing/{id}">{title}</a><div class="meta">{cat} · {loc} · posted {date}</div></div><div class="listing-price">{price}</div></article>"#,
        id = l.id,
        title = Esc(&l.title),
        cat = Esc(cat.name),
        loc = Esc(l.location_name()),
        date = l.date.pretty(),
        price = price(l.price_cents, cat),
    )
}

fn search_box(f: &Filters) -> String {
    let mut out = String::new();
    html!(
        out,
        r#"<form class="row" role="search" method="get" action="/listings"><label for="q" class="sr-only">Search listings</label><div class="autocomplete"><input id="q" name="q" type="search" placeholder="Search listings" value="{}" {}>{}</div><label for="category" class="sr-only">Category</label><select id="category" name="category"><option value="">All categories</option>"#,
        Esc(&f.q),
        suggest::input_attrs("q-suggestions"),
        suggest::list("q-suggestions"),
    );
    options(
        &mut out,
        CATEGORIES.iter().map(|c| (c.slug, c.name)),
        Some(&f.category),
    );
    out.push_str(r#"</select><label for="location" class="sr-only">Location</label><select id="location" name="location"><option value="">All locations</option>"#);
    options(&mut out, LOCATIONS.iter().copied(), Some(&f.location));
    out.push_str(r#"</select><button type="submit" class="primary">Search</button></form>"#);
    out
}

pub fn home(listings: &[Listing]) -> String {
    let mut out = String::from(r#"<section class="card"><h1>Buy, sell and swap near you</h1>"#);
    out.push_str(&search_box(&Filters::default()));
    out.push_str(r#"</section><h2>Browse by category</h2><div class="cols">"#);
    for c in CATEGORIES {
        let n = listings.iter().filter(|l| l.category == c.slug).count();
        html!(
            out,
            r#"<a href="/listings?category={}">{} <span class="muted">({n})</span></a>"#,
            c.slug,
            Esc(c.name)
        );
    }
    out.push_str(r#"</div><h2>Browse by location</h2><div class="cols">"#);
    for (slug, name) in LOCATIONS {
        let n = listings.iter().filter(|l| l.location == *slug).count();
        html!(
            out,
            r#"<a href="/listings?location={slug}">{name} <span class="muted">({n})</span></a>"#
        );
    }
    out.push_str("</div><h2>Just posted</h2>");
    for l in listings.iter().take(8) {
        out.push_str(&row(l));
    }
    out.push_str(r#"<p><a href="/listings">See all listings →</a></p>"#);
    out
}

pub fn results_title(f: &Filters) -> String {
    let what = CATEGORIES
        .iter()
        .find(|c| c.slug == f.category)
        .map_or("Listings", |c| c.name);
    let mut t = what.to_string();
    if !f.location.is_empty() {
        t.push_str(&format!(" in {}", location_name(&f.location)));
    }
    if !f.q.is_empty() {
        t.push_str(&format!(" matching “{}”", f.q));
    }
    t
}

fn dollars(cents: Option<u64>) -> String {
    cents
        .map(|c| {
            if c % 100 == 0 {
                (c / 100).to_string()
            } else {
                format!("{}.{:02}", c / 100, c % 100)
            }
        })
        .unwrap_or_default()
}

pub fn results(f: &Filters, items: &[&Listing], pager: &Pager, sorts: &[(&str, &str)]) -> String {
    let mut out = String::new();
    html!(out, "<h1>{}</h1>", Esc(&results_title(f)));
    out.push_str(&search_box(f));
    out.push_str(r#"<div class="layout-2" style="margin-top:14px"><aside class="sidebar" aria-label="Filters"><h2>Filters</h2><form method="get" action="/listings" class="stack">"#);
    html!(
        out,
        r#"<input type="hidden" name="q" value="{}">"#,
        Esc(&f.q)
    );
    out.push_str(r#"<label for="f-category">Category</label><select id="f-category" name="category"><option value="">All</option>"#);
    options(
        &mut out,
        CATEGORIES.iter().map(|c| (c.slug, c.name)),
        Some(&f.category),
    );
    out.push_str(r#"</select><label for="f-location">Location</label><select id="f-location" name="location"><option value="">All</option>"#);
    options(&mut out, LOCATIONS.iter().copied(), Some(&f.location));
    html!(
        out,
        r#"</select><label for="min_price">Min price ($)</label><input id="min_price" name="min_price" type="number" min="0" step="any" value="{}"><label for="max_price">Max price ($)</label><input id="max_price" name="max_price" type="number" min="0" step="any" value="{}"><label for="f-sort">Sort by</label><select id="f-sort" name="sort">"#,
        dollars(f.min_price),
        dollars(f.max_price)
    );
    options(&mut out, sorts.iter().copied(), Some(f.sort));
    out.push_str(r#"</select><button type="submit" class="primary">Apply filters</button><a href="/listings">Clear all</a></form></aside><section>"#);
    html!(out, r#"<p class="muted">{}</p>"#, pager.summary());
    if items.is_empty() {
        out.push_str(r#"<p class="notice info">No listings match these filters.</p>"#);
    }
    for l in items {
        out.push_str(&row(l));
    }
    let (min, max) = (dollars(f.min_price), dollars(f.max_price));
    out.push_str(&pager.nav(|n| {
        let page = if n > 1 { n.to_string() } else { String::new() };
        let sort = if f.sort == "newest" { "" } else { f.sort };
        format!(
            "/listings{}",
            query(&[
                ("q", &f.q),
                ("category", &f.category),
                ("location", &f.location),
                ("min_price", &min),
                ("max_price", &max),
                ("seller", &f.seller),
                ("sort", sort),
                ("page", &page),
            ])
        )
    }));
    out.push_str("</section></div>");
    out
}

/// `flash` is shown at the top; `sent` confirms a message inside the contact section, where
/// the redirect after sending lands (`#contact`), so the visitor sees it without scrolling up.
pub fn listing(l: &Listing, visitor: &Visitor, flash: Option<&str>, sent: bool) -> String {
    let cat = l.category();
    let mut out = String::new();
    html!(
        out,
        r#"<nav class="breadcrumbs" aria-label="Breadcrumb"><ol><li><a href="/">Home</a></li><li><a href="/listings?category={}">{}</a></li><li><a href="/listings?category={}&amp;location={}">{}</a></li><li aria-current="page">{}</li></ol></nav>"#,
        cat.slug,
        Esc(cat.name),
        cat.slug,
        l.location,
        Esc(l.location_name()),
        Esc(&l.title)
    );
    if let Some(f) = flash {
        out.push_str(&notice("ok", f));
    }
    out.push_str(r#"<div class="listing"><div>"#);
    if l.image_url.is_empty() {
        out.push_str(r#"<p class="card muted">The seller did not add a photo.</p>"#);
    } else {
        html!(
            out,
            r#"<img class="hero" src="{}" alt="Photo of {}" width="600" height="450">"#,
            Esc(&l.image_url),
            Esc(&l.title)
        );
    }
    html!(
        out,
        r#"<h2>Description</h2><p>{}</p></div><div><div class="row" style="justify-content:space-between"><h1>{}</h1><button type="button" class="icon-button save" aria-label="Save listing" aria-pressed="false" onclick="this.setAttribute('aria-pressed', this.getAttribute('aria-pressed') === 'true' ? 'false' : 'true'); this.textContent = this.getAttribute('aria-pressed') === 'true' ? '♥' : '♡'">♡</button></div><p class="listing-price">{}</p><table class="data"><tr><th scope="row">Category</th><td>{}</td></tr><tr><th scope="row">Location</th><td>{}</td></tr><tr><th scope="row">Condition</th><td>{}</td></tr><tr><th scope="row">Posted</th><td>{}</td></tr><tr><th scope="row">Seller</th><td><a href="/listings?seller={}">{}</a></td></tr></table>"#,
        Esc(&l.description),
        Esc(&l.title),
        price(l.price_cents, cat),
        Esc(cat.name),
        Esc(l.location_name()),
        Esc(l.condition.as_deref().unwrap_or("—")),
        l.date.pretty(),
        Esc(&l.seller),
        Esc(&l.seller),
    );
    // The honest rough edge: a div that acts as a button, with no role and no keyboard access.
    html!(
        out,
        r#"<div class="reveal" onclick="this.textContent = 'Call or text {}'">Show phone number</div>"#,
        l.phone()
    );
    if visitor.user.as_deref() == Some(l.seller.as_str()) {
        html!(
            out,
            r#"<form method="post" action="/listing/{}/delete" data-confirm="Delete “{}”? This cannot be undone." data-confirm-label="Delete listing"><button type="submit" class="danger">Delete this listing</button></form>"#,
            l.id,
            Esc(&l.title)
        );
    } else {
        let name = visitor
            .user
            .as_deref()
            .map(crate::sandbox::seed::capitalise)
            .unwrap_or_default();
        let email = visitor
            .user
            .as_deref()
            .map(|u| format!("{u}@example.com"))
            .unwrap_or_default();
        html!(
            out,
            r#"<section id="contact" class="card" aria-labelledby="contact-h" style="margin-top:12px"><h2 id="contact-h">Contact the seller</h2>{sent}<form method="post" action="/listing/{id}/contact" class="stack"><label for="c-name">Your name</label><input id="c-name" name="name" type="text" required value="{name}"><label for="c-email">Your email</label><input id="c-email" name="email" type="email" required value="{email}"><label for="c-message">Message</label><textarea id="c-message" name="message" required>Hi, is this still available?</textarea><button type="submit" class="primary">Send message</button></form></section>"#,
            id = l.id,
            sent = if sent {
                notice("ok", "Your message was sent to the seller.")
            } else {
                String::new()
            },
            name = Esc(&name),
            email = Esc(&email)
        );
    }
    out.push_str("</div></div>");
    out
}

pub fn post_form(conditions: &[&str]) -> String {
    let mut out = String::from(
        r#"<h1>Post a listing</h1><form method="post" action="/post" class="card form-grid"><label for="title">Title</label><input id="title" name="title" type="text" required maxlength="100"><label for="category">Category</label><select id="category" name="category" required><option value="">Choose a category</option>"#,
    );
    options(&mut out, CATEGORIES.iter().map(|c| (c.slug, c.name)), None);
    out.push_str(r#"</select><label for="location">Location</label><select id="location" name="location" required><option value="">Choose a location</option>"#);
    options(&mut out, LOCATIONS.iter().copied(), None);
    out.push_str(r#"</select><label for="price">Price ($)</label><input id="price" name="price" type="text" inputmode="decimal" required placeholder="0 for free"><label for="condition">Condition</label><select id="condition" name="condition"><option value="">Not applicable</option>"#);
    options(&mut out, conditions.iter().map(|c| (*c, *c)), None);
    out.push_str(r#"</select><label for="image_url">Image URL</label><input id="image_url" name="image_url" type="url" placeholder="https://…"><label for="description">Description</label><textarea id="description" name="description" required maxlength="4000"></textarea><div class="full"><button type="submit" class="primary">Publish listing</button></div></form>"#);
    out
}

pub fn my_listings(mine: &[&Listing], deleted: Option<&str>) -> String {
    let mut out = String::from("<h1>My listings</h1>");
    if let Some(id) = deleted {
        out.push_str(&notice("ok", &format!("Listing {id} was deleted.")));
    }
    out.push_str(r#"<p><a class="button primary" href="/post">Post a new listing</a></p>"#);
    if mine.is_empty() {
        out.push_str("<p>You have no listings.</p>");
    }
    for l in mine {
        out.push_str(&row(l));
    }
    out
}
