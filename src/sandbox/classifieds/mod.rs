//! The classifieds board: listings by category and location, search and filters, posting,
//! contacting a seller, deleting one's own listing.

mod data;
mod views;

use std::sync::{Arc, Mutex};

use axum::Router;
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{Html, IntoResponse};
use axum::routing::{get, post};
use serde::Serialize;
use serde_json::json;

use super::layout::{PER_PAGE, Pager, Shell, shell};
use super::seed::{TODAY, USER_NAMES};
use super::suggest::{self, Suggestion};
use super::web::{
    self, Core, Fail, Fields, FormFields, QueryFields, Reply, SiteApp, Visitor, see_other,
};
use crate::lock::lock;
use data::{CATEGORIES, CONDITIONS, LOCATIONS, Listing};

pub(super) const NAME: &str = "Swapboard";

pub(super) fn router(seed: u64) -> Router {
    let app = Arc::new(Board::new(seed));
    let routes = Router::new()
        .route("/", get(home))
        .route("/listings", get(listings))
        .route(suggest::ENDPOINT, get(suggest))
        .route("/listing/{id}", get(listing))
        .route("/listing/{id}/contact", post(contact))
        .route("/listing/{id}/delete", post(delete))
        .route("/post", get(post_form).post(post_listing))
        .route("/my", get(my_listings))
        .route("/img/l/{file}", get(image));
    web::finish(app, routes)
}

struct Board {
    core: Core,
    state: Mutex<BoardState>,
    pristine: BoardState,
}

#[derive(Debug, Clone)]
struct BoardState {
    /// Newest first.
    listings: Vec<Listing>,
    created: Vec<Listing>,
    deleted: Vec<Deleted>,
    messages: Vec<Message>,
    next_id: u32,
}

#[derive(Debug, Clone, Serialize)]
struct Deleted {
    id: u32,
    title: String,
    seller: String,
    seeded: bool,
}

#[derive(Debug, Clone, Serialize)]
struct Message {
    id: u32,
    listing_id: u32,
    listing_title: String,
    to: String,
    from_user: Option<String>,
    name: String,
    email: String,
    body: String,
}

impl Board {
    fn new(seed: u64) -> Board {
        let listings = data::seeded(seed);
        let pristine = BoardState {
            next_id: data::FIRST_ID + listings.len() as u32,
            listings,
            created: Vec::new(),
            deleted: Vec::new(),
            messages: Vec::new(),
        };
        let users = std::iter::once("emma")
            .chain(USER_NAMES.iter().copied())
            .map(|u| (u.to_string(), format!("{u}123")));
        Board {
            core: Core::new(seed ^ 0xc1a5, users),
            state: Mutex::new(pristine.clone()),
            pristine,
        }
    }

    fn render(&self, visitor: &Visitor, title: &str, body: &str) -> Html<String> {
        Html(self.page(visitor, title, body))
    }

    fn find(&self, raw: &str) -> Result<Listing, Fail> {
        let st = lock(&self.state);
        raw.parse::<u32>()
            .ok()
            .and_then(|id| st.listings.iter().find(|l| l.id == id).cloned())
            .ok_or_else(|| {
                Fail::not_found(format!(
                    "There is no listing {raw}. It may have been deleted."
                ))
            })
    }
}

impl SiteApp for Board {
    fn core(&self) -> &Core {
        &self.core
    }

    fn page(&self, visitor: &Visitor, title: &str, body: &str) -> String {
        let header = views::header(visitor);
        shell(&Shell {
            site_name: NAME,
            title,
            header: &header,
            body,
            footer: "Swapboard is a sandbox classifieds board built into dreamscope. Nothing here is real.",
        })
    }

    fn reset(&self) {
        *lock(&self.state) = self.pristine.clone();
    }

    fn snapshot(&self) -> serde_json::Value {
        let st = lock(&self.state);
        let created: Vec<serde_json::Value> = st
            .created
            .iter()
            .map(|l| {
                let mut v = json!(l);
                if let Some(o) = v.as_object_mut() {
                    o.insert(
                        "deleted".into(),
                        st.deleted.iter().any(|d| d.id == l.id).into(),
                    );
                }
                v
            })
            .collect();
        json!({
            "site": "classifieds",
            "listings_created": created,
            "listings_deleted": st.deleted,
            "messages": st.messages,
            "listing_count": st.listings.len(),
        })
    }

    fn stylesheet(&self) -> &'static str {
        concat!(
            include_str!("../assets/base.css"),
            include_str!("../assets/classifieds.css")
        )
    }
}

type App = State<Arc<Board>>;

async fn home(State(app): App, visitor: Visitor) -> Html<String> {
    let body = {
        let st = lock(&app.state);
        views::home(&st.listings)
    };
    app.render(&visitor, "Local classifieds", &body)
}

/// The search and filter form's values, validated.
#[derive(Debug, Default)]
pub struct Filters {
    pub q: String,
    pub category: String,
    pub location: String,
    pub min_price: Option<u64>,
    pub max_price: Option<u64>,
    pub seller: String,
    pub sort: &'static str,
}

const SORTS: &[(&str, &str)] = &[
    ("newest", "Newest first"),
    ("price_asc", "Price: low to high"),
    ("price_desc", "Price: high to low"),
];
const MAX_PRICE: u64 = 100_000_000;

impl Filters {
    fn parse(q: &Fields) -> Result<Filters, Fail> {
        let category = match q.get("category") {
            None => String::new(),
            Some(_) => q
                .choice(
                    "category",
                    &CATEGORIES.iter().map(|c| c.slug).collect::<Vec<_>>(),
                )?
                .to_string(),
        };
        let location = match q.get("location") {
            None => String::new(),
            Some(_) => q
                .choice(
                    "location",
                    &LOCATIONS.iter().map(|l| l.0).collect::<Vec<_>>(),
                )?
                .to_string(),
        };
        let sort = match q.get("sort") {
            None => "newest",
            Some(_) => q.choice("sort", &SORTS.iter().map(|s| s.0).collect::<Vec<_>>())?,
        };
        let min_price = q.price("min_price", MAX_PRICE)?;
        let max_price = q.price("max_price", MAX_PRICE)?;
        if let (Some(lo), Some(hi)) = (min_price, max_price)
            && lo > hi
        {
            return Err(Fail::invalid(
                "The field “min_price” must not be above “max_price”.",
            ));
        }
        Ok(Filters {
            q: q.optional_text("q", 100)?.unwrap_or_default(),
            category,
            location,
            min_price,
            max_price,
            seller: q.optional_text("seller", 64)?.unwrap_or_default(),
            sort,
        })
    }

    fn matches(&self, l: &Listing) -> bool {
        let terms = self.q.to_lowercase();
        let text = format!("{} {}", l.title, l.description).to_lowercase();
        (self.category.is_empty() || l.category == self.category)
            && (self.location.is_empty() || l.location == self.location)
            && (self.seller.is_empty() || l.seller == self.seller)
            && self.min_price.is_none_or(|p| l.price_cents >= p)
            && self.max_price.is_none_or(|p| l.price_cents <= p)
            && terms.split_whitespace().all(|t| text.contains(t))
    }
}

/// The search box's autocomplete: titles of the listings there are now, newest first.
async fn suggest(State(app): App, QueryFields(q): QueryFields) -> axum::Json<Vec<Suggestion>> {
    suggest::answer(&q, |typed| {
        let st = lock(&app.state);
        suggest::by_title(
            &st.listings,
            typed,
            |l| &l.title,
            |l| format!("/listing/{}", l.id),
        )
    })
}

async fn listings(State(app): App, visitor: Visitor, QueryFields(q): QueryFields) -> Reply {
    let filters = Filters::parse(&q)?;
    let page = q.optional_number("page", 1, 100_000)?.unwrap_or(1) as usize;
    let body = {
        let st = lock(&app.state);
        let mut hits: Vec<&Listing> = st.listings.iter().filter(|l| filters.matches(l)).collect();
        match filters.sort {
            "price_asc" => hits.sort_by_key(|l| l.price_cents),
            "price_desc" => hits.sort_by_key(|l| std::cmp::Reverse(l.price_cents)),
            _ => {}
        }
        let pager = Pager::new(hits.len(), page, PER_PAGE).ok_or_else(|| {
            Fail::not_found(format!("There is no page {page} of these listings."))
        })?;
        views::results(&filters, &hits[pager.range()], &pager, SORTS)
    };
    let title = views::results_title(&filters);
    Ok(app.render(&visitor, &title, &body).into_response())
}

async fn listing(
    State(app): App,
    visitor: Visitor,
    Path(id): Path<String>,
    QueryFields(q): QueryFields,
) -> Reply {
    let l = app.find(&id)?;
    let flash = q.get("posted").map(|_| "Your listing is live.");
    let sent = q.get("sent").is_some();
    let body = views::listing(&l, &visitor, flash, sent);
    Ok(app.render(&visitor, &l.title, &body).into_response())
}

async fn contact(
    State(app): App,
    visitor: Visitor,
    Path(id): Path<String>,
    FormFields(f): FormFields,
) -> Reply {
    let l = app.find(&id)?;
    let name = f.text("name", 100)?;
    let email = f.text("email", 200)?;
    if !email.contains('@') || email.contains(char::is_whitespace) {
        return Err(Fail::invalid(
            "The field “email” must be an email address such as you@example.com.",
        ));
    }
    let body = f.text("message", 2000)?;
    {
        let mut st = lock(&app.state);
        let id = st.messages.len() as u32 + 1;
        st.messages.push(Message {
            id,
            listing_id: l.id,
            listing_title: l.title.clone(),
            to: l.seller.clone(),
            from_user: visitor.user.clone(),
            name,
            email,
            body,
        });
    }
    Ok(see_other(&format!("/listing/{}?sent=1#contact", l.id)))
}

async fn delete(State(app): App, visitor: Visitor, Path(id): Path<String>) -> Reply {
    let user = visitor.require(&format!("/listing/{id}"))?;
    let l = app.find(&id)?;
    if l.seller != user {
        return Err(Fail::forbidden("You can only delete your own listings."));
    }
    {
        let mut st = lock(&app.state);
        st.listings.retain(|x| x.id != l.id);
        st.deleted.push(Deleted {
            id: l.id,
            title: l.title.clone(),
            seller: l.seller.clone(),
            seeded: l.seeded,
        });
    }
    Ok(see_other(&format!("/my?deleted={}", l.id)))
}

async fn post_form(State(app): App, visitor: Visitor) -> Reply {
    visitor.require("/post")?;
    let body = views::post_form(CONDITIONS);
    Ok(app
        .render(&visitor, "Post a listing", &body)
        .into_response())
}

fn image_url(f: &Fields) -> Result<Option<String>, Fail> {
    let Some(url) = f.optional_text("image_url", 500)? else {
        return Ok(None);
    };
    let ok = (url.starts_with("https://")
        || url.starts_with("http://")
        || (url.starts_with('/') && !url.starts_with("//")))
        && !url.contains(char::is_whitespace);
    if ok {
        Ok(Some(url))
    } else {
        Err(Fail::invalid(
            "The field “image_url” must be a web address starting with https:// or http://.",
        ))
    }
}

async fn post_listing(State(app): App, visitor: Visitor, FormFields(f): FormFields) -> Reply {
    let user = visitor.require("/post")?;
    let title = f.text("title", 100)?;
    let cats: Vec<&str> = CATEGORIES.iter().map(|c| c.slug).collect();
    let category = f.choice("category", &cats)?;
    let locs: Vec<&str> = LOCATIONS.iter().map(|l| l.0).collect();
    let location = f.choice("location", &locs)?;
    let price_cents = f
        .price("price", MAX_PRICE)?
        .ok_or_else(|| Fail::bad_request("The field “price” is required (use 0 for free)."))?;
    let condition = match f.get("condition") {
        None => None,
        Some(_) => Some(f.choice("condition", CONDITIONS)?.to_string()),
    };
    let description = f.text("description", 4000)?;
    let image = image_url(&f)?;
    let id = {
        let mut st = lock(&app.state);
        let id = st.next_id;
        st.next_id += 1;
        let l = Listing {
            id,
            title,
            category,
            location,
            price_cents,
            condition,
            description,
            image_url: image.unwrap_or_default(),
            seller: user,
            posted: TODAY.to_string(),
            date: TODAY,
            seeded: false,
        };
        st.listings.insert(0, l.clone());
        st.created.push(l);
        id
    };
    Ok(see_other(&format!("/listing/{id}?posted=1")))
}

async fn my_listings(State(app): App, visitor: Visitor, QueryFields(q): QueryFields) -> Reply {
    let user = visitor.require("/my")?;
    let body = {
        let st = lock(&app.state);
        let mine: Vec<&Listing> = st.listings.iter().filter(|l| l.seller == user).collect();
        views::my_listings(&mine, q.get("deleted"))
    };
    Ok(app.render(&visitor, "My listings", &body).into_response())
}

async fn image(State(app): App, Path(file): Path<String>) -> Reply {
    let id = file.strip_suffix(".svg").unwrap_or("");
    let l = app.find(id)?;
    let hue = CATEGORIES
        .iter()
        .position(|c| c.slug == l.category)
        .unwrap_or(0) as u32
        * 45
        + 260;
    let svg = super::layout::placeholder_svg(&l.title, hue);
    Ok(([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response())
}
