//! The shop's HTML. Pure functions from data to markup; every dynamic value goes through `Esc`.

use super::catalog::{CATEGORIES, Catalog, Product};
use super::{CartLine, MAX_QTY, Order, subtotal};
use crate::sandbox::layout::{Esc, Pager, html, money, notice, options, query};
use crate::sandbox::suggest;
use crate::sandbox::web::{Fail, Visitor, account_links};

const CART_ICON: &str = r#"<svg viewBox="0 0 24 24" aria-hidden="true" focusable="false"><path fill="currentColor" d="M7 18a2 2 0 1 0 0 4 2 2 0 0 0 0-4zm10 0a2 2 0 1 0 0 4 2 2 0 0 0 0-4zM6.2 6l.9 5.2A2 2 0 0 0 9.1 13h7.6a2 2 0 0 0 1.9-1.4L20.8 6H6.2zM5.4 2H2v2h2l3 13h12v-2H8.6l-.4-2h.0L5.4 2z"/></svg>"#;

pub fn header(visitor: &Visitor, cart_count: u32) -> String {
    let mut out = String::from(
        r#"<nav class="main-nav" aria-label="Categories"><div class="menu"><button type="button" class="menu-button" aria-haspopup="true" aria-expanded="false">All categories ▾</button><ul class="menu-list">"#,
    );
    for c in CATEGORIES {
        html!(
            out,
            r#"<li><a href="/category/{}">{}</a></li>"#,
            c.slug,
            Esc(c.name)
        );
    }
    out.push_str("</ul></div></nav>");
    html!(
        out,
        r#"<form class="search" role="search" method="get" action="/search"><label for="q" class="sr-only">Search products</label><input id="q" name="q" type="search" placeholder="Search products" role="combobox" aria-expanded="false" {}><button type="submit" class="primary">Search</button>{}</form>"#,
        suggest::input_attrs("q-suggestions"),
        suggest::list("q-suggestions"),
    );
    let orders = if visitor.user.is_some() {
        r#"<a href="/orders">Orders</a>"#
    } else {
        ""
    };
    out.push_str(&account_links(visitor, orders));
    // The honest rough edge: an icon-only control named only by aria-label.
    html!(
        out,
        r#"<a class="icon-button cart-link" href="/cart" aria-label="Cart">{CART_ICON}{}</a>"#,
        if cart_count > 0 {
            format!(r#"<span class="badge">{cart_count}</span>"#)
        } else {
            String::new()
        }
    );
    out
}

pub fn stars(tenths: u32, count: usize) -> String {
    if count == 0 {
        return r#"<span class="muted">No reviews yet</span>"#.to_string();
    }
    let full = ((tenths + 5) / 10).min(5) as usize;
    format!(
        r#"<span class="stars" aria-label="Rated {}.{} out of 5">{}{}</span> <span class="muted">{}.{} ({count} review{})</span>"#,
        tenths / 10,
        tenths % 10,
        "★".repeat(full),
        "☆".repeat(5 - full),
        tenths / 10,
        tenths % 10,
        if count == 1 { "" } else { "s" }
    )
}

fn card(p: &Product) -> String {
    format!(
        r#"<article class="product-card"><a href="/product/{id}"><img src="/img/p/{id}.svg" alt="" width="200" height="150"></a><a class="title" href="/product/{id}">{title}</a><div>{stars}</div><div class="price">{price}</div></article>"#,
        id = p.id,
        title = Esc(&p.title),
        stars = stars(p.rating_tenths(), p.reviews.len()),
        price = money(p.price),
    )
}

pub fn home(catalog: &Catalog) -> String {
    let mut out = String::new();
    // The honest rough edge: a div that acts as a close button (no role, no name, no keyboard).
    out.push_str(
        r#"<section class="promo"><div class="promo-close" onclick="this.parentNode.remove()">✕</div><h1>Summer sale: up to 40% off</h1><p>Free standard shipping on orders over $50.</p></section>"#,
    );
    out.push_str(r#"<h2>Shop by category</h2><div class="cat-tiles">"#);
    for c in CATEGORIES {
        html!(out, r#"<a href="/category/{}">{}</a>"#, c.slug, Esc(c.name));
    }
    out.push_str("</div><h2>Top rated</h2><div class=\"grid\">");
    let mut best: Vec<&Product> = catalog
        .products
        .iter()
        .filter(|p| p.reviews.len() >= 3)
        .collect();
    best.sort_by_key(|p| (std::cmp::Reverse(p.rating_tenths()), p.id));
    for p in best.iter().take(8) {
        out.push_str(&card(p));
    }
    out.push_str("</div><h2>New arrivals</h2><div class=\"grid\">");
    for p in catalog.products.iter().rev().take(4) {
        out.push_str(&card(p));
    }
    out.push_str("</div>");
    out
}

const SORTS: &[(&str, &str)] = &[
    ("featured", "Featured"),
    ("relevance", "Relevance"),
    ("price_asc", "Price: low to high"),
    ("price_desc", "Price: high to low"),
    ("rating", "Customer rating"),
];

fn sorts(search: bool) -> impl Iterator<Item = &'static (&'static str, &'static str)> {
    SORTS.iter().filter(move |(k, _)| {
        if search {
            *k != "featured"
        } else {
            *k != "relevance"
        }
    })
}

pub fn check_sort(sort: &str, search: bool) -> Result<(), Fail> {
    if sorts(search).any(|(k, _)| *k == sort) {
        Ok(())
    } else {
        let names: Vec<&str> = sorts(search).map(|(k, _)| *k).collect();
        Err(Fail::invalid(format!(
            "The field “sort” must be one of: {}.",
            names.join(", ")
        )))
    }
}

#[allow(clippy::too_many_arguments)]
pub fn listing(
    title: &str,
    breadcrumbs: &str,
    items: &[&Product],
    pager: &Pager,
    base: &str,
    keep: &[(&str, &str)],
    sort: &str,
    search: bool,
) -> String {
    let mut out = String::from(breadcrumbs);
    html!(out, "<h1>{}</h1>", Esc(title));
    html!(
        out,
        r#"<div class="toolbar"><p class="muted">{}</p><form method="get" action="{}" class="row">"#,
        pager.summary(),
        Esc(base)
    );
    for (k, v) in keep {
        html!(
            out,
            r#"<input type="hidden" name="{}" value="{}">"#,
            Esc(k),
            Esc(v)
        );
    }
    out.push_str(r#"<label for="sort">Sort by</label><select id="sort" name="sort">"#);
    options(&mut out, sorts(search).copied(), Some(sort));
    out.push_str(r#"</select><button type="submit">Apply</button></form></div>"#);
    if items.is_empty() {
        out.push_str(
            r#"<p class="notice info">No products match. Try fewer or different words.</p>"#,
        );
    }
    out.push_str(r#"<div class="grid">"#);
    for p in items {
        out.push_str(&card(p));
    }
    out.push_str("</div>");
    let default_sort = if search { "relevance" } else { "featured" };
    out.push_str(&pager.nav(|n| {
        let mut pairs: Vec<(&str, String)> =
            keep.iter().map(|(k, v)| (*k, v.to_string())).collect();
        if sort != default_sort {
            pairs.push(("sort", sort.to_string()));
        }
        if n > 1 {
            pairs.push(("page", n.to_string()));
        }
        let refs: Vec<(&str, &str)> = pairs.iter().map(|(k, v)| (*k, v.as_str())).collect();
        format!("{base}{}", query(&refs))
    }));
    out
}

pub fn product(p: &Product, related: &[&Product], added: bool) -> String {
    let cat = p.category();
    let mut out = String::new();
    html!(
        out,
        r#"<nav class="breadcrumbs" aria-label="Breadcrumb"><ol><li><a href="/">Home</a></li><li><a href="/category/{}">{}</a></li><li aria-current="page">{}</li></ol></nav>"#,
        cat.slug,
        Esc(cat.name),
        Esc(&p.title)
    );
    if added {
        out.push_str(&notice("ok", "Added to your cart."));
    }
    html!(
        out,
        r#"<div class="product"><div><img src="/img/p/{id}.svg" alt="{title}" width="520" height="390"></div><div><h1>{title}</h1><p class="muted">by {brand}</p><p>{stars}</p><p class="price">{price}</p><p>{stock}</p>"#,
        id = p.id,
        title = Esc(&p.title),
        brand = Esc(p.brand),
        stars = stars(p.rating_tenths(), p.reviews.len()),
        price = money(p.price),
        stock = if p.stock == 0 {
            "<span class=\"muted\">Temporarily out of stock: ships in 2 weeks</span>".to_string()
        } else {
            format!("In stock ({} left)", p.stock)
        },
    );
    html!(
        out,
        r#"<form class="buy-box stack" method="post" action="/cart/add"><input type="hidden" name="product_id" value="{}">"#,
        p.id
    );
    for o in &p.options {
        html!(
            out,
            r#"<label for="opt-{f}">{l}</label><select id="opt-{f}" name="{f}" required><option value="">Choose a {ll}</option>"#,
            f = o.field,
            l = o.label,
            ll = o.label.to_lowercase()
        );
        for v in &o.values {
            html!(out, r#"<option value="{v}">{v}</option>"#, v = Esc(v));
        }
        out.push_str("</select>");
    }
    html!(
        out,
        r#"<label for="qty">Quantity</label><input id="qty" name="qty" type="number" min="1" max="{MAX_QTY}" value="1"><button type="submit" class="primary">Add to cart</button></form>"#
    );
    html!(
        out,
        r#"<h2>About this item</h2><p>{}</p>"#,
        Esc(&p.description)
    );
    html!(
        out,
        r#"<table class="data"><tr><th scope="row">Brand</th><td>{}</td></tr><tr><th scope="row">Category</th><td>{}</td></tr><tr><th scope="row">Item number</th><td>{}</td></tr></table></div></div>"#,
        Esc(p.brand),
        Esc(cat.name),
        p.id
    );
    html!(
        out,
        r#"<section aria-labelledby="reviews-h"><h2 id="reviews-h">Customer reviews ({})</h2>"#,
        p.reviews.len()
    );
    if p.reviews.is_empty() {
        out.push_str(r#"<p class="muted">No reviews yet.</p>"#);
    }
    for r in &p.reviews {
        html!(
            out,
            r#"<article class="review"><h3><span class="stars" aria-label="{s} out of 5 stars">{full}{empty}</span> {title}</h3><p class="muted">{author} · {date}</p><p>{body}</p></article>"#,
            s = r.stars,
            full = "★".repeat(usize::from(r.stars)),
            empty = "☆".repeat(5 - usize::from(r.stars.min(5))),
            title = Esc(&r.title),
            author = Esc(&r.author),
            date = r.date.pretty(),
            body = Esc(&r.body)
        );
    }
    out.push_str("</section><h2>Customers also viewed</h2><div class=\"grid\">");
    for r in related {
        out.push_str(&card(r));
    }
    out.push_str("</div>");
    out
}

fn options_text(line: &CartLine) -> String {
    line.options
        .iter()
        .map(|(k, v)| format!("{}: {}", crate::sandbox::seed::capitalise(k), v))
        .collect::<Vec<_>>()
        .join(" · ")
}

pub fn cart(lines: &[(CartLine, &Product)], flash: Option<&str>) -> String {
    let mut out = String::from("<h1>Your cart</h1>");
    if let Some(f) = flash {
        out.push_str(&notice("ok", f));
    }
    if lines.is_empty() {
        out.push_str(r#"<p>Your cart is empty.</p><p><a class="button primary" href="/">Continue shopping</a></p>"#);
        return out;
    }
    out.push_str(r#"<table class="data"><thead><tr><th scope="col">Item</th><th scope="col">Price</th><th scope="col">Quantity</th><th scope="col">Total</th><th scope="col"><span class="sr-only">Remove</span></th></tr></thead><tbody>"#);
    for (l, p) in lines {
        html!(
            out,
            r#"<tr><td><a href="/product/{id}">{title}</a><div class="muted">{opts}</div></td><td>{price}</td><td><form method="post" action="/cart/update" class="row"><input type="hidden" name="line" value="{line}"><label for="qty-{line}" class="sr-only">Quantity of {title}</label><input id="qty-{line}" name="qty" type="number" min="0" max="{MAX_QTY}" value="{qty}" style="width:70px"><button type="submit">Update</button></form></td><td>{total}</td><td><form method="post" action="/cart/remove"><input type="hidden" name="line" value="{line}"><button type="submit" class="link">Remove</button></form></td></tr>"#,
            id = p.id,
            title = Esc(&p.title),
            opts = Esc(&options_text(l)),
            price = money(p.price),
            line = l.line,
            qty = l.qty,
            total = money(p.price * u64::from(l.qty)),
        );
    }
    html!(
        out,
        r#"</tbody></table><p class="cart-total">Subtotal: {}</p><p><a class="button primary" href="/checkout">Proceed to checkout</a> <a href="/">Continue shopping</a></p>"#,
        money(subtotal(lines))
    );
    out
}

pub fn checkout(
    lines: &[(CartLine, &Product)],
    sub: u64,
    name: &str,
    shipping: &[(&str, &str, u64)],
    payments: &[(&str, &str)],
) -> String {
    let mut out = String::from("<h1>Checkout</h1>");
    if lines.is_empty() {
        out.push_str(r#"<p>Your cart is empty.</p><p><a class="button primary" href="/">Continue shopping</a></p>"#);
        return out;
    }
    out.push_str(
        r#"<div class="layout-2" style="grid-template-columns: 1fr 320px"><div class="card">"#,
    );
    html!(
        out,
        r#"<form method="post" action="/checkout" data-confirm="Place this order for {sub} plus shipping? This cannot be undone." data-confirm-label="Place order">
<fieldset class="form-grid"><legend><h2>Shipping address</h2></legend>
<label for="full_name">Full name</label><input id="full_name" name="full_name" type="text" required value="{name}" autocomplete="name">
<label for="street">Street address</label><input id="street" name="street" type="text" required autocomplete="street-address">
<label for="city">City</label><input id="city" name="city" type="text" required autocomplete="address-level2">
<label for="postcode">Postcode</label><input id="postcode" name="postcode" type="text" required autocomplete="postal-code">
</fieldset><fieldset class="stack"><legend><h2>Delivery</h2></legend>"#,
        sub = money(sub),
        name = Esc(name)
    );
    for (i, (k, label, cost)) in shipping.iter().enumerate() {
        let price = if *k == "standard" && sub >= 5000 {
            "Free".to_string()
        } else {
            money(*cost)
        };
        html!(
            out,
            r#"<label><input type="radio" name="shipping" value="{k}"{}> {label}: {price}</label>"#,
            if i == 0 { " checked" } else { "" }
        );
    }
    out.push_str(r#"</fieldset><fieldset class="stack"><legend><h2>Payment</h2></legend><label for="payment">Pay with</label><select id="payment" name="payment">"#);
    for (k, label) in payments {
        html!(out, r#"<option value="{k}">{label}</option>"#);
    }
    out.push_str(r#"</select></fieldset><p><button type="submit" class="primary">Place order</button></p></form></div><aside class="sidebar" aria-label="Order summary"><h2>Order summary</h2><ul>"#);
    for (l, p) in lines {
        html!(
            out,
            "<li>{} × {} <span class=\"muted\">{}</span></li>",
            l.qty,
            Esc(&p.title),
            Esc(&options_text(l))
        );
    }
    html!(
        out,
        r#"</ul><p class="cart-total">Subtotal: {}</p></aside></div>"#,
        money(sub)
    );
    out
}

pub fn orders(orders: &[Order]) -> String {
    let mut out = String::from("<h1>Your orders</h1>");
    if orders.is_empty() {
        out.push_str("<p>You have not placed any orders yet.</p>");
        return out;
    }
    out.push_str(r#"<table class="data"><thead><tr><th scope="col">Order</th><th scope="col">Date</th><th scope="col">Items</th><th scope="col">Total</th><th scope="col">Status</th></tr></thead><tbody>"#);
    for o in orders {
        html!(
            out,
            r##"<tr><td><a href="/orders/{id}">Order #{id}</a></td><td>{date}</td><td>{items}</td><td>{total}</td><td><span class="tag">{status}</span></td></tr>"##,
            id = o.id,
            date = o.date(),
            items = o.items.iter().map(|i| i.qty).sum::<u32>(),
            total = Esc(&o.total),
            status = Esc(&o.status),
        );
    }
    out.push_str("</tbody></table>");
    out
}

pub fn order(o: &Order, placed: bool) -> String {
    let mut out = String::new();
    html!(out, "<h1>Order #{}</h1>", o.id);
    if placed {
        out.push_str(&notice("ok", "Thank you! Your order has been placed."));
    }
    html!(
        out,
        r#"<p class="muted">Placed on {} · <span class="tag">{}</span></p><table class="data"><thead><tr><th scope="col">Item</th><th scope="col">Options</th><th scope="col">Qty</th><th scope="col">Price</th></tr></thead><tbody>"#,
        o.date(),
        Esc(&o.status)
    );
    for i in &o.items {
        let opts: Vec<String> = i.options.iter().map(|(k, v)| format!("{k}: {v}")).collect();
        html!(
            out,
            r#"<tr><td><a href="/product/{}">{}</a></td><td>{}</td><td>{}</td><td>{}</td></tr>"#,
            i.product_id,
            Esc(&i.title),
            Esc(&opts.join(", ")),
            i.qty,
            money(i.unit_price_cents * u64::from(i.qty))
        );
    }
    html!(
        out,
        r#"</tbody></table><p>Subtotal {} · Shipping {} ({})</p><p class="cart-total">Total {}</p><h2>Shipping to</h2><address>{}<br>{}<br>{} {}</address><p><a href="/orders">All orders</a></p>"#,
        money(o.subtotal_cents),
        money(o.shipping_cents),
        Esc(&o.shipping_method),
        Esc(&o.total),
        Esc(&o.address.full_name),
        Esc(&o.address.street),
        Esc(&o.address.city),
        Esc(&o.address.postcode)
    );
    out
}
