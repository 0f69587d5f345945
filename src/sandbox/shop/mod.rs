//! The shop: categories, search, product pages with options, cart, checkout, order history.

mod catalog;
mod views;

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use axum::Router;
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use serde::Serialize;
use serde_json::json;

use super::layout::{PER_PAGE, Pager, Shell, shell};
use super::seed::{Date, TODAY, USER_NAMES};
use super::suggest::{self, Suggestion};
use super::web::{
    self, Core, Fail, FormFields, QueryFields, Reply, SiteApp, Visitor, see_other, set_cookie,
};
use crate::lock::lock;
use catalog::{CATEGORIES, Catalog, Product};

pub(super) const NAME: &str = "Marketly";

pub(super) fn router(seed: u64) -> Router {
    let app = Arc::new(Shop::new(seed));
    let routes = Router::new()
        .route("/", get(home))
        .route("/category/{slug}", get(category))
        .route("/search", get(search))
        .route(suggest::ENDPOINT, get(suggest))
        .route("/product/{id}", get(product))
        .route("/img/p/{file}", get(image))
        .route("/cart", get(cart))
        .route("/cart/add", post(cart_add))
        .route("/cart/update", post(cart_update))
        .route("/cart/remove", post(cart_remove))
        .route("/checkout", get(checkout_form).post(checkout))
        .route("/orders", get(orders))
        .route("/orders/{id}", get(order));
    web::finish(app, routes)
}

struct Shop {
    core: Core,
    catalog: Catalog,
    state: Mutex<ShopState>,
    pristine: ShopState,
}

#[derive(Debug, Clone)]
struct ShopState {
    /// Carts by session id: a guest gets a session when adding to the cart, and signing in
    /// keeps it, so the cart follows the browser as on real shops.
    carts: BTreeMap<String, Cart>,
    orders: Vec<Order>,
    next_order: u32,
}

#[derive(Debug, Clone, Default)]
struct Cart {
    lines: Vec<CartLine>,
    next_line: u32,
}

#[derive(Debug, Clone, Serialize)]
struct CartLine {
    line: u32,
    product_id: u32,
    qty: u32,
    options: BTreeMap<String, String>,
}

#[derive(Debug, Clone, Serialize)]
struct OrderItem {
    product_id: u32,
    title: String,
    qty: u32,
    options: BTreeMap<String, String>,
    unit_price_cents: u64,
}

#[derive(Debug, Clone, Serialize)]
struct Address {
    full_name: String,
    street: String,
    city: String,
    postcode: String,
}

#[derive(Debug, Clone, Serialize)]
struct Order {
    id: u32,
    user: String,
    items: Vec<OrderItem>,
    subtotal_cents: u64,
    shipping_cents: u64,
    total_cents: u64,
    total: String,
    shipping_method: String,
    payment: String,
    address: Address,
    date: String,
    status: String,
    #[serde(skip)]
    seeded: bool,
}

pub(super) const MAX_QTY: u64 = 10;
const SHIPPING: &[(&str, &str, u64)] = &[
    ("standard", "Standard (3–5 days), free over $50", 499),
    ("express", "Express (next day)", 1499),
];
const PAYMENTS: &[(&str, &str)] = &[
    ("visa-4242", "Visa ending in 4242"),
    ("mastercard-5555", "Mastercard ending in 5555"),
];

fn shipping_cost(method: &str, subtotal: u64) -> u64 {
    match method {
        "standard" if subtotal >= 5000 => 0,
        m => SHIPPING.iter().find(|s| s.0 == m).map_or(0, |s| s.2),
    }
}

fn full_name(user: &str) -> String {
    if user == "emma" {
        "Emma Johnson".to_string()
    } else {
        super::seed::capitalise(user)
    }
}

impl Shop {
    fn new(seed: u64) -> Shop {
        let catalog = Catalog::seeded(seed);
        let pristine = ShopState::seeded(&catalog);
        let users = std::iter::once("emma")
            .chain(USER_NAMES.iter().copied())
            .map(|u| (u.to_string(), format!("{u}123")));
        Shop {
            core: Core::new(seed ^ 0x5150, users),
            catalog,
            state: Mutex::new(pristine.clone()),
            pristine,
        }
    }

    fn cart_count(&self, visitor: &Visitor) -> u32 {
        let Some(sid) = &visitor.sid else { return 0 };
        lock(&self.state)
            .carts
            .get(sid)
            .map_or(0, |c| c.lines.iter().map(|l| l.qty).sum())
    }

    fn render(&self, visitor: &Visitor, title: &str, body: &str) -> Html<String> {
        Html(self.page(visitor, title, body))
    }

    fn item(&self, line: &CartLine) -> Option<OrderItem> {
        let p = self.catalog.get(line.product_id)?;
        Some(OrderItem {
            product_id: p.id,
            title: p.title.clone(),
            qty: line.qty,
            options: line.options.clone(),
            unit_price_cents: p.price,
        })
    }
}

impl ShopState {
    /// Two past orders for the demo user, so order history is not empty on a fresh site.
    fn seeded(catalog: &Catalog) -> ShopState {
        let mut orders = Vec::new();
        for (i, (ids, days)) in [(&[1004u32, 1013][..], 40u32), (&[1020u32][..], 12)]
            .iter()
            .enumerate()
        {
            let items: Vec<OrderItem> = ids
                .iter()
                .filter_map(|id| catalog.get(*id))
                .map(|p| OrderItem {
                    product_id: p.id,
                    title: p.title.clone(),
                    qty: 1,
                    options: p
                        .options
                        .iter()
                        .filter_map(|o| o.values.first().map(|v| (o.field.to_string(), v.clone())))
                        .collect(),
                    unit_price_cents: p.price,
                })
                .collect();
            let subtotal: u64 = items
                .iter()
                .map(|it| it.unit_price_cents * u64::from(it.qty))
                .sum();
            let shipping = shipping_cost("standard", subtotal);
            orders.push(Order {
                id: 1001 + i as u32,
                user: "emma".to_string(),
                items,
                subtotal_cents: subtotal,
                shipping_cents: shipping,
                total_cents: subtotal + shipping,
                total: super::layout::money(subtotal + shipping),
                shipping_method: "standard".to_string(),
                payment: "visa-4242".to_string(),
                address: Address {
                    full_name: "Emma Johnson".to_string(),
                    street: "12 Elm Street".to_string(),
                    city: "Portland".to_string(),
                    postcode: "97201".to_string(),
                },
                date: TODAY.minus_days(*days).to_string(),
                status: "delivered".to_string(),
                seeded: true,
            });
        }
        ShopState {
            carts: BTreeMap::new(),
            orders,
            next_order: 1003,
        }
    }
}

impl SiteApp for Shop {
    fn core(&self) -> &Core {
        &self.core
    }

    fn page(&self, visitor: &Visitor, title: &str, body: &str) -> String {
        let header = views::header(visitor, self.cart_count(visitor));
        shell(&Shell {
            site_name: NAME,
            title,
            header: &header,
            body,
            footer: "Marketly is a sandbox shop built into dreamscope. Nothing here is for sale.",
        })
    }

    fn reset(&self) {
        *lock(&self.state) = self.pristine.clone();
    }

    fn snapshot(&self) -> serde_json::Value {
        let st = lock(&self.state);
        let mut cart = Vec::new();
        for (sid, c) in &st.carts {
            let user = self.core.user_of(sid);
            for line in &c.lines {
                if let Some(item) = self.item(line) {
                    cart.push(json!({
                        "product_id": item.product_id,
                        "title": item.title,
                        "qty": item.qty,
                        "options": item.options,
                        "unit_price_cents": item.unit_price_cents,
                        "user": user,
                    }));
                }
            }
        }
        let orders: Vec<&Order> = st.orders.iter().filter(|o| !o.seeded).collect();
        json!({ "site": "shop", "cart": cart, "orders": orders })
    }

    fn stylesheet(&self) -> &'static str {
        concat!(
            include_str!("../assets/base.css"),
            include_str!("../assets/shop.css")
        )
    }
}

type App = State<Arc<Shop>>;

async fn home(State(app): App, visitor: Visitor) -> Html<String> {
    let body = views::home(&app.catalog);
    app.render(&visitor, "Home", &body)
}

fn page_number(q: &web::Fields) -> Result<usize, Fail> {
    Ok(q.optional_number("page", 1, 100_000)?.unwrap_or(1) as usize)
}

fn sort_products(products: &mut [&Product], sort: &str) {
    match sort {
        "price_asc" => products.sort_by_key(|p| (p.price, p.id)),
        "price_desc" => products.sort_by_key(|p| (std::cmp::Reverse(p.price), p.id)),
        "rating" => products.sort_by_key(|p| (std::cmp::Reverse(p.rating_tenths()), p.id)),
        _ => {}
    }
}

fn paged<'a>(items: &'a [&'a Product], page: usize) -> Result<(Pager, &'a [&'a Product]), Fail> {
    let pager = Pager::new(items.len(), page, PER_PAGE)
        .ok_or_else(|| Fail::not_found(format!("There is no page {page} of these results.")))?;
    Ok((pager, &items[pager.range()]))
}

async fn category(
    State(app): App,
    visitor: Visitor,
    Path(slug): Path<String>,
    QueryFields(q): QueryFields,
) -> Reply {
    let (ci, cat) = CATEGORIES
        .iter()
        .enumerate()
        .find(|(_, c)| c.slug == slug)
        .ok_or_else(|| Fail::not_found(format!("There is no category “{slug}”.")))?;
    let sort = q.get("sort").unwrap_or("featured");
    views::check_sort(sort, false)?;
    let mut products: Vec<&Product> = app.catalog.in_category(ci).collect();
    sort_products(&mut products, sort);
    let (pager, items) = paged(&products, page_number(&q)?)?;
    let base = format!("/category/{}", cat.slug);
    let body = views::listing(
        cat.name,
        &format!(
            r#"<nav class="breadcrumbs" aria-label="Breadcrumb"><ol><li><a href="/">Home</a></li><li aria-current="page">{}</li></ol></nav>"#,
            super::layout::escape(cat.name)
        ),
        items,
        &pager,
        &base,
        &[],
        sort,
        false,
    );
    Ok(app.render(&visitor, cat.name, &body).into_response())
}

async fn search(State(app): App, visitor: Visitor, QueryFields(q): QueryFields) -> Reply {
    let term = q.text("q", 100)?;
    let sort = q.get("sort").unwrap_or("relevance");
    views::check_sort(sort, true)?;
    let mut products = app.catalog.search(&term);
    sort_products(&mut products, sort);
    let (pager, items) = paged(&products, page_number(&q)?)?;
    let title = format!("Results for “{term}”");
    let body = views::listing(
        &title,
        "",
        items,
        &pager,
        "/search",
        &[("q", &term)],
        sort,
        true,
    );
    Ok(app.render(&visitor, &title, &body).into_response())
}

/// The search box's autocomplete: products as the search ranks them.
async fn suggest(State(app): App, QueryFields(q): QueryFields) -> axum::Json<Vec<Suggestion>> {
    suggest::answer(&q, |typed| {
        app.catalog.search(typed).into_iter().map(|p| Suggestion {
            title: p.title.clone(),
            url: format!("/product/{}", p.id),
        })
    })
}

fn find_product<'a>(app: &'a Shop, raw: &str) -> Result<&'a Product, Fail> {
    raw.parse::<u32>()
        .ok()
        .and_then(|id| app.catalog.get(id))
        .ok_or_else(|| Fail::not_found(format!("There is no product {raw}.")))
}

async fn product(
    State(app): App,
    visitor: Visitor,
    Path(id): Path<String>,
    QueryFields(q): QueryFields,
) -> Reply {
    let p = find_product(&app, &id)?;
    let related: Vec<&Product> = app
        .catalog
        .in_category(p.category)
        .filter(|r| r.id != p.id)
        .take(4)
        .collect();
    let body = views::product(p, &related, q.get("added").is_some());
    Ok(app.render(&visitor, &p.title, &body).into_response())
}

async fn image(State(app): App, Path(file): Path<String>) -> Reply {
    let id = file.strip_suffix(".svg").unwrap_or("");
    let p = find_product(&app, id)?;
    let hue = (p.category as u32) * 36 + (p.id % 7) * 5;
    let svg = super::layout::placeholder_svg(&p.title, hue);
    Ok(([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response())
}

/// The visitor's session id, creating a guest session (and its cookie) if there is none.
fn ensure_session(
    app: &Shop,
    visitor: &Visitor,
) -> (String, Option<(header::HeaderName, header::HeaderValue)>) {
    match &visitor.sid {
        Some(sid) => (sid.clone(), None),
        None => {
            let sid = app.core.new_session(None);
            let cookie = set_cookie(&sid);
            (sid, Some(cookie))
        }
    }
}

fn with_cookie(
    cookie: Option<(header::HeaderName, header::HeaderValue)>,
    res: Response,
) -> Response {
    match cookie {
        Some(c) => ([c], res).into_response(),
        None => res,
    }
}

async fn cart_add(State(app): App, visitor: Visitor, FormFields(f): FormFields) -> Reply {
    let raw = f.text("product_id", 20)?;
    let p = find_product(&app, &raw)?;
    let qty = f.optional_number("qty", 1, MAX_QTY)?.unwrap_or(1) as u32;
    let mut options = BTreeMap::new();
    for o in &p.options {
        let allowed: Vec<&str> = o.values.iter().map(String::as_str).collect();
        let v = f.get(o.field).ok_or_else(|| {
            Fail::bad_request(format!(
                "Please choose a {} (field “{}”).",
                o.label.to_lowercase(),
                o.field
            ))
        })?;
        if !allowed.contains(&v) {
            return Err(Fail::invalid(format!(
                "The field “{}” must be one of: {}.",
                o.field,
                allowed.join(", ")
            )));
        }
        options.insert(o.field.to_string(), v.to_string());
    }
    let (sid, cookie) = ensure_session(&app, &visitor);
    {
        let mut st = lock(&app.state);
        let cart = st.carts.entry(sid).or_default();
        match cart
            .lines
            .iter_mut()
            .find(|l| l.product_id == p.id && l.options == options)
        {
            Some(line) => line.qty = (line.qty + qty).min(MAX_QTY as u32),
            None => {
                cart.next_line += 1;
                let line = cart.next_line;
                cart.lines.push(CartLine {
                    line,
                    product_id: p.id,
                    qty,
                    options,
                });
            }
        }
    }
    Ok(with_cookie(cookie, see_other("/cart?added=1")))
}

async fn cart(State(app): App, visitor: Visitor, QueryFields(q): QueryFields) -> Html<String> {
    let lines = cart_items(&app, &visitor);
    let notice = if q.get("added").is_some() {
        Some("Added to your cart.")
    } else if q.get("updated").is_some() {
        Some("Your cart was updated.")
    } else {
        None
    };
    let body = views::cart(&lines, notice);
    app.render(&visitor, "Your cart", &body)
}

/// The visitor's cart lines with their products (lines whose product vanished are skipped).
fn cart_items<'a>(app: &'a Shop, visitor: &Visitor) -> Vec<(CartLine, &'a Product)> {
    let Some(sid) = &visitor.sid else {
        return Vec::new();
    };
    let st = lock(&app.state);
    st.carts
        .get(sid)
        .map(|c| {
            c.lines
                .iter()
                .filter_map(|l| app.catalog.get(l.product_id).map(|p| (l.clone(), p)))
                .collect()
        })
        .unwrap_or_default()
}

fn edit_line(
    app: &Shop,
    visitor: &Visitor,
    line: u64,
    edit: impl FnOnce(&mut Cart, usize),
) -> Result<(), Fail> {
    let missing = || Fail::not_found(format!("There is no line {line} in your cart."));
    let sid = visitor.sid.as_ref().ok_or_else(missing)?;
    let mut st = lock(&app.state);
    let cart = st.carts.get_mut(sid).ok_or_else(missing)?;
    let idx = cart
        .lines
        .iter()
        .position(|l| u64::from(l.line) == line)
        .ok_or_else(missing)?;
    edit(cart, idx);
    Ok(())
}

async fn cart_update(State(app): App, visitor: Visitor, FormFields(f): FormFields) -> Reply {
    let line = f.number("line", 1, u64::from(u32::MAX))?;
    let qty = f.number("qty", 0, MAX_QTY)? as u32;
    edit_line(&app, &visitor, line, |cart, i| {
        if qty == 0 {
            cart.lines.remove(i);
        } else {
            cart.lines[i].qty = qty;
        }
    })?;
    Ok(see_other("/cart?updated=1"))
}

async fn cart_remove(State(app): App, visitor: Visitor, FormFields(f): FormFields) -> Reply {
    let line = f.number("line", 1, u64::from(u32::MAX))?;
    edit_line(&app, &visitor, line, |cart, i| {
        cart.lines.remove(i);
    })?;
    Ok(see_other("/cart?updated=1"))
}

fn subtotal(lines: &[(CartLine, &Product)]) -> u64 {
    lines.iter().map(|(l, p)| p.price * u64::from(l.qty)).sum()
}

async fn checkout_form(State(app): App, visitor: Visitor) -> Reply {
    let user = visitor.require("/checkout")?;
    let lines = cart_items(&app, &visitor);
    let body = views::checkout(
        &lines,
        subtotal(&lines),
        &full_name(&user),
        SHIPPING,
        PAYMENTS,
    );
    Ok(app.render(&visitor, "Checkout", &body).into_response())
}

async fn checkout(State(app): App, visitor: Visitor, FormFields(f): FormFields) -> Reply {
    let user = visitor.require("/checkout")?;
    let address = Address {
        full_name: f.text("full_name", 100)?,
        street: f.text("street", 200)?,
        city: f.text("city", 100)?,
        postcode: f.text("postcode", 20)?,
    };
    let methods: Vec<&str> = SHIPPING.iter().map(|s| s.0).collect();
    let method = f.choice("shipping", &methods)?;
    let payments: Vec<&str> = PAYMENTS.iter().map(|p| p.0).collect();
    let payment = f.choice("payment", &payments)?;
    let sid = visitor.sid.clone().unwrap_or_default();
    let id = {
        let mut st = lock(&app.state);
        let lines = st
            .carts
            .get(&sid)
            .map(|c| c.lines.clone())
            .unwrap_or_default();
        let items: Vec<OrderItem> = lines.iter().filter_map(|l| app.item(l)).collect();
        if items.is_empty() {
            return Err(Fail::bad_request(
                "Your cart is empty: add something before checking out.",
            ));
        }
        let sub: u64 = items
            .iter()
            .map(|i| i.unit_price_cents * u64::from(i.qty))
            .sum();
        let ship = shipping_cost(method, sub);
        let id = st.next_order;
        st.next_order += 1;
        st.orders.push(Order {
            id,
            user,
            items,
            subtotal_cents: sub,
            shipping_cents: ship,
            total_cents: sub + ship,
            total: super::layout::money(sub + ship),
            shipping_method: method.to_string(),
            payment: payment.to_string(),
            address,
            date: TODAY.to_string(),
            status: "placed".to_string(),
            seeded: false,
        });
        st.carts.remove(&sid);
        id
    };
    Ok(see_other(&format!("/orders/{id}?placed=1")))
}

async fn orders(State(app): App, visitor: Visitor) -> Reply {
    let user = visitor.require("/orders")?;
    let mine: Vec<Order> = {
        let st = lock(&app.state);
        st.orders
            .iter()
            .filter(|o| o.user == user)
            .rev()
            .cloned()
            .collect()
    };
    let body = views::orders(&mine);
    Ok(app.render(&visitor, "Your orders", &body).into_response())
}

async fn order(
    State(app): App,
    visitor: Visitor,
    Path(id): Path<String>,
    QueryFields(q): QueryFields,
) -> Reply {
    let user = visitor.require(&format!("/orders/{id}"))?;
    let found = {
        let st = lock(&app.state);
        id.parse::<u32>().ok().and_then(|n| {
            st.orders
                .iter()
                .find(|o| o.id == n && o.user == user)
                .cloned()
        })
    };
    let order = found.ok_or_else(|| Fail::not_found(format!("You have no order {id}.")))?;
    let body = views::order(&order, q.get("placed").is_some());
    Ok(app
        .render(&visitor, &format!("Order #{}", order.id), &body)
        .into_response())
}

impl Order {
    fn date(&self) -> String {
        let mut parts = self.date.split('-').filter_map(|p| p.parse::<u32>().ok());
        match (parts.next(), parts.next(), parts.next()) {
            (Some(y), Some(m), Some(d)) => Date { y: y as i32, m, d }.pretty(),
            _ => self.date.clone(),
        }
    }
}
