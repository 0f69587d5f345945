//! The sandbox sites in real Chromium, driven only through the Browser port, as an agent
//! drives them: pages are observed, forms are filled by typing, selecting and clicking, and
//! every result is checked twice, in `/__state` and on the page the browser lands on.
//! Plain HTTP is used only to read `/__state` and to call `/__reset`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use common::has_text;
use common::visit::{Visit, lookup};
use dreamscope::domain::{Action, Element, ElementId, Observation};
use dreamscope::sandbox::Site;

// ---------------------------------------------------------------- helpers (the harness: common::visit)

/// Like `lookup`, but the element must be there.
fn expect<'a>(obs: &'a Observation, role: &str, name: &str) -> &'a Element {
    lookup(obs, role, name).unwrap_or_else(|| panic!("no [{role}] named {name:?} in\n{obs}"))
}

/// The interactive element with exactly this role and name.
fn exact<'a>(obs: &'a Observation, role: &str, name: &str) -> &'a Element {
    obs.elements
        .iter()
        .find(|e| e.id.is_some() && e.role == role && e.name == name)
        .unwrap_or_else(|| panic!("no [{role}] named exactly {name:?} in\n{obs}"))
}

fn count(obs: &Observation, role: &str, name: &str) -> usize {
    obs.elements
        .iter()
        .filter(|e| e.id.is_some() && e.role == role && e.name.contains(name))
        .count()
}

fn options(e: &Element) -> Vec<&str> {
    e.options.iter().map(String::as_str).collect()
}

fn path_of(url: &str) -> String {
    let u = url::Url::parse(url).expect("the browser reports a URL");
    match u.query() {
        Some(q) => format!("{}?{q}", u.path()),
        None => u.path().to_string(),
    }
}

fn assert_text(obs: &Observation, text: &str) {
    assert!(has_text(obs, text), "{text:?} is not in view:\n{obs}");
}

fn assert_no_text(obs: &Observation, text: &str) {
    assert!(!has_text(obs, text), "{text:?} should be gone:\n{obs}");
}

// ---------------------------------------------------------------- shop

#[tokio::test]
async fn shop_pages_render_in_chromium_with_the_controls_a_shopper_needs() {
    let v = Visit::start(Site::Shop).await;

    let home = v.open("/").await;
    assert_eq!(home.title, "Home · Marketly");
    // The icon-only cart link is named by its aria-label alone.
    let cart = exact(&home, "link", "Cart");
    assert_eq!(cart.href.as_deref(), Some(v.url("/cart").as_str()));
    exact(&home, "button", "All categories ▾");
    exact(&home, "combobox", "Search products");
    exact(&home, "button", "Search");
    exact(&home, "link", "Sign in");
    for category in ["Electronics", "Home & Kitchen", "Clothing", "Office"] {
        exact(&home, "link", category);
    }
    assert_text(&home, "Top rated");
    // The div that acts as the promo's close button has no role: it is observed as
    // `clickable`, and clicking it works.
    let close = exact(&home, "clickable", "✕").id.expect("an id");
    assert_text(&home, "Summer sale: up to 40% off");
    v.act(Action::Click { id: close }).await;
    let home = v.observe().await;
    assert_no_text(&home, "Summer sale");
    assert!(lookup(&home, "clickable", "✕").is_none());

    let category = v.open("/category/clothing").await;
    assert_eq!(category.title, "Clothing · Marketly");
    assert_text(&category, "Showing 1–20 of 36");
    exact(&category, "link", "Home");
    let sort = exact(&category, "combobox", "Sort by");
    assert_eq!(sort.value.as_deref(), Some("Featured"));
    assert_eq!(
        options(sort),
        [
            "Featured",
            "Price: low to high",
            "Price: high to low",
            "Customer rating"
        ]
    );
    exact(&category, "button", "Apply");
    let (bottom, next) = v.seek("link", "Next →").await;
    assert_eq!(
        bottom.element(next).and_then(|e| e.href.as_deref()),
        Some(v.url("/category/clothing?page=2").as_str())
    );

    // Search as a shopper does: type into the box and press Enter.
    v.open("/").await;
    let done = v
        .type_into("combobox", "Search products", "hoodie", true)
        .await;
    assert_eq!(path_of(&done.url), "/search?q=hoodie");
    let results = v.observe().await;
    assert_eq!(results.title, "Results for “hoodie” · Marketly");
    assert_text(&results, "Showing 1–5 of 5");
    let sort = exact(&results, "combobox", "Sort by");
    assert_eq!(sort.value.as_deref(), Some("Relevance"));
    assert_eq!(count(&results, "link", "Hoodie"), 5, "{results}");

    // The product page, reached by clicking a result.
    let done = v.click("link", "Hoodie").await;
    assert!(path_of(&done.url).starts_with("/product/"), "{}", done.url);
    let product = v.observe().await;
    assert!(product.title.contains("Hoodie"), "{}", product.title);
    exact(&product, "link", "Clothing");
    let colour = exact(&product, "combobox", "Colour");
    assert_eq!(colour.value.as_deref(), Some("Choose a colour"));
    assert!(colour.options.len() >= 2, "{colour}");
    let size = exact(&product, "combobox", "Size");
    assert_eq!(options(size), ["Choose a size", "XS", "S", "M", "L", "XL"]);
    let qty = exact(&product, "spinbutton", "Quantity");
    assert_eq!(qty.value.as_deref(), Some("1"));
    exact(&product, "button", "Add to cart");
    v.seek_text("Customer reviews").await;

    let cart = v.open("/cart").await;
    assert_eq!(cart.title, "Your cart · Marketly");
    assert_text(&cart, "Your cart is empty.");
    exact(&cart, "link", "Continue shopping");

    let signin = v.open("/signin").await;
    assert_eq!(signin.title, "Sign in · Marketly");
    exact(&signin, "textbox", "User name");
    let password = exact(&signin, "textbox", "Password");
    assert!(password.is_password());
    exact(&signin, "button", "Sign in");
    assert_text(&signin, "Demo account: emma / emma123");

    // Order history and one order, for the demo user's seeded orders.
    v.fill_sign_in("emma").await;
    let orders = v.open("/orders").await;
    assert_eq!(orders.title, "Your orders · Marketly");
    exact(&orders, "link", "Orders");
    exact(&orders, "button", "Sign out");
    let newest = exact(&orders, "link", "Order #1002");
    let oldest = exact(&orders, "link", "Order #1001");
    assert!(newest.bbox.y < oldest.bbox.y, "newest first");
    assert_text(&orders, "delivered");
    v.click("link", "Order #1001").await;
    let order = v.observe().await;
    assert_eq!(order.title, "Order #1001 · Marketly");
    assert_text(&order, "Emma Johnson");
    exact(&order, "link", "All orders");

    // A 404 in the site's layout, still for the signed-in shopper.
    let missing = v.open("/no/such/page").await;
    assert_eq!(missing.title, "Page not found · Marketly");
    assert_text(&missing, "Error 404");
    assert_text(&missing, "Signed in as emma");
    exact(&missing, "link", "Back to the home page");
    exact(&missing, "link", "Cart");
    v.close().await;
}

#[tokio::test]
async fn shop_add_to_cart_with_chosen_options_then_check_out_through_the_modal_places_an_order() {
    let v = Visit::start(Site::Shop).await;
    let category = v.open("/category/clothing").await;
    let title = common::visit::first_product_link(&category)
        .map(|e| e.name.clone())
        .expect("a product title link");
    v.click("link", &title).await;
    let product = v.observe().await;
    let colour = exact(&product, "combobox", "Colour").options[1].clone();

    // A guest fills the cart: colour and size chosen by select, quantity typed.
    v.choose("Colour", &colour).await;
    v.choose("Size", "M").await;
    v.type_into("spinbutton", "Quantity", "2", false).await;
    let chosen = v.observe().await;
    assert_eq!(
        exact(&chosen, "combobox", "Colour").value.as_deref(),
        Some(colour.as_str())
    );
    assert_eq!(
        exact(&chosen, "combobox", "Size").value.as_deref(),
        Some("M")
    );
    assert_eq!(
        exact(&chosen, "spinbutton", "Quantity").value.as_deref(),
        Some("2")
    );
    let done = v.click("button", "Add to cart").await;
    assert_eq!(path_of(&done.url), "/cart?added=1");

    let cart = v.observe().await;
    assert_text(&cart, "Added to your cart.");
    exact(&cart, "link", &title);
    assert_text(&cart, &format!("Colour: {colour} · Size: M"));
    let qty = expect(&cart, "spinbutton", "Quantity of");
    assert_eq!(qty.value.as_deref(), Some("2"));
    exact(&cart, "button", "Update");
    exact(&cart, "button", "Remove");
    let state = v.state().await;
    let line = &state["cart"][0];
    assert_eq!(line["title"], title.as_str());
    assert_eq!(line["qty"], 2);
    assert_eq!(line["options"]["colour"], colour.as_str());
    assert_eq!(line["options"]["size"], "M");
    assert!(line["user"].is_null(), "a guest's cart: {state}");

    // Checking out asks a guest to sign in, then comes back to the checkout.
    let done = v.click("link", "Proceed to checkout").await;
    assert_eq!(path_of(&done.url), "/signin?next=%2Fcheckout");
    assert_text(&v.observe().await, "Please sign in to continue.");
    let done = v.fill_sign_in("emma").await;
    assert_eq!(path_of(&done.url), "/checkout");
    assert_eq!(
        v.state().await["cart"][0]["user"],
        "emma",
        "the cart survived signing in"
    );

    let checkout = v.observe().await;
    assert_eq!(checkout.title, "Checkout · Marketly");
    assert_eq!(
        exact(&checkout, "textbox", "Full name").value.as_deref(),
        Some("Emma Johnson")
    );
    v.type_into("textbox", "Full name", "Emma J. Johnson", false)
        .await;
    v.type_into("textbox", "Street address", "42 Harbor Way", false)
        .await;
    v.type_into("textbox", "City", "Seattle", false).await;
    v.type_into("textbox", "Postcode", "98101", false).await;
    let (delivery, express) = v.seek("radio", "Express").await;
    assert_eq!(expect(&delivery, "radio", "Standard").checked, Some(true));
    v.act(Action::Click { id: express }).await;
    let (pay, _) = v.seek("combobox", "Pay with").await;
    assert_eq!(
        options(exact(&pay, "combobox", "Pay with")),
        ["Visa ending in 4242", "Mastercard ending in 5555"]
    );
    v.choose("Pay with", "Mastercard ending in 5555").await;
    let filled = v.observe().await;
    assert_eq!(expect(&filled, "radio", "Express").checked, Some(true));

    // Place order opens a confirmation modal; cancelling it places nothing.
    let done = v.click("button", "Place order").await;
    assert!(!done.navigated, "the modal holds the form back");
    let modal = v.observe().await;
    assert_text(&modal, "Are you sure?");
    assert_text(&modal, "plus shipping? This cannot be undone.");
    v.click("button", "Cancel").await;
    let after_cancel = v.observe().await;
    assert_no_text(&after_cancel, "Are you sure?");
    assert_eq!(v.state().await["orders"], serde_json::json!([]));

    // Again, and this time confirm with the modal's own button.
    v.click("button", "Place order").await;
    let modal = v.observe().await;
    let done = v
        .act(Action::Click {
            id: dialog_button(&modal, "Place order"),
        })
        .await;
    assert_eq!(path_of(&done.url), "/orders/1003?placed=1");
    let placed = v.observe().await;
    assert_eq!(placed.title, "Order #1003 · Marketly");
    assert_text(&placed, "Thank you! Your order has been placed.");
    exact(&placed, "link", &title);

    let state = v.state().await;
    let order = &state["orders"][0];
    assert_eq!(order["id"], 1003);
    assert_eq!(order["user"], "emma");
    assert_eq!(order["status"], "placed");
    assert_eq!(order["items"][0]["title"], title.as_str());
    assert_eq!(order["items"][0]["qty"], 2);
    assert_eq!(order["items"][0]["options"]["colour"], colour.as_str());
    assert_eq!(order["items"][0]["options"]["size"], "M");
    assert_eq!(order["shipping_method"], "express");
    assert_eq!(order["payment"], "mastercard-5555");
    assert_eq!(
        order["address"],
        serde_json::json!({
            "full_name": "Emma J. Johnson",
            "street": "42 Harbor Way",
            "city": "Seattle",
            "postcode": "98101",
        })
    );
    assert_eq!(state["cart"], serde_json::json!([]), "the cart is emptied");

    // The order heads the history.
    v.click("link", "Orders").await;
    let history = v.observe().await;
    let newest = exact(&history, "link", "Order #1003");
    assert!(newest.bbox.y < exact(&history, "link", "Order #1002").bbox.y);
    assert_text(&history, "placed");
    v.close().await;
}

#[tokio::test]
async fn hover_menus_open_on_every_site_and_their_links_navigate() {
    let mut v = Visit::start(Site::Shop).await;
    for (site, menu, link, lands) in [
        (Site::Shop, "All categories ▾", "Books", "/category/books"),
        (
            Site::Classifieds,
            "Categories ▾",
            "Bikes",
            "/listings?category=bikes",
        ),
        (Site::Forum, "Subforums ▾", "Travel", "/f/travel"),
    ] {
        if v.server.site() != site {
            v = v.switch_to(site).await;
        }
        // The sign-in page has no other link of that name, so the link is the menu's.
        let shut = v.open("/signin").await;
        assert!(
            lookup(&shut, "link", link).is_none(),
            "{site}: the menu starts shut\n{shut}"
        );
        let button = exact(&shut, "button", menu).id.expect("an id");
        v.act(Action::Hover { id: button }).await;
        let open = v.observe().await;
        let item = exact(&open, "link", link);
        assert!(
            item.bbox.y > exact(&open, "button", menu).bbox.y,
            "{site}: the menu drops below its button"
        );
        let done = v
            .act(Action::Click {
                id: item.id.expect("an id"),
            })
            .await;
        assert_eq!(path_of(&done.url), lands, "{site}");
        let page = v.observe().await;
        assert!(page.title.starts_with(link), "{site}: {}", page.title);
    }
    v.close().await;
}

/// Types `typed` into a site's search box without Enter: its autocomplete lists suggestions
/// that hold the typed text, and clicking the first opens that page (a path starting with
/// `opens`, titled after the suggestion). Every site shares the mechanism, so one check.
async fn autocomplete_shows_suggestions(
    site: Site,
    (role, name): (&str, &str),
    typed: &str,
    opens: &str,
    site_name: &str,
) {
    let v = Visit::start(site).await;
    v.open("/").await;
    let done = v.type_into(role, name, typed, false).await;
    assert!(!done.navigated, "no Enter, no search");
    let obs = v.observe().await;
    let suggestions: Vec<&Element> = obs
        .elements
        .iter()
        .filter(|e| e.id.is_some() && e.role == "option")
        .collect();
    assert!(!suggestions.is_empty(), "suggestions are listed:\n{obs}");
    assert!(
        suggestions
            .iter()
            .all(|e| e.name.to_lowercase().contains(typed)),
        "{obs}"
    );
    let first = suggestions[0].name.clone();
    let done = v
        .act(Action::Click {
            id: suggestions[0].id.expect("an id"),
        })
        .await;
    assert!(path_of(&done.url).starts_with(opens), "{}", done.url);
    assert_eq!(v.observe().await.title, format!("{first} · {site_name}"));
    v.close().await;
}

#[tokio::test]
async fn shop_autocomplete_shows_suggestions_after_typing_without_enter() {
    let search = ("combobox", "Search products");
    autocomplete_shows_suggestions(Site::Shop, search, "hood", "/product/", "Marketly").await;
}

#[tokio::test]
async fn classifieds_autocomplete_shows_suggestions_after_typing_without_enter() {
    let search = ("searchbox", "Search listings");
    autocomplete_shows_suggestions(Site::Classifieds, search, "sofa", "/listing/", "Swapboard")
        .await;
}

#[tokio::test]
async fn forum_autocomplete_shows_suggestions_after_typing_without_enter() {
    let search = ("searchbox", "Search posts");
    autocomplete_shows_suggestions(Site::Forum, search, "recipe", "/post/", "Threadline").await;
}

// ---------------------------------------------------------------- classifieds

#[tokio::test]
async fn classifieds_pages_render_in_chromium_with_the_controls_a_buyer_and_seller_need() {
    let v = Visit::start(Site::Classifieds).await;

    let home = v.open("/").await;
    assert_eq!(home.title, "Local classifieds · Swapboard");
    exact(&home, "button", "Categories ▾");
    exact(&home, "link", "All listings");
    exact(&home, "link", "Post a listing");
    exact(&home, "link", "Sign in");
    exact(&home, "searchbox", "Search listings");
    let category = exact(&home, "combobox", "Category");
    assert_eq!(category.value.as_deref(), Some("All categories"));
    assert!(options(category).contains(&"Free stuff"), "{category}");
    let location = exact(&home, "combobox", "Location");
    assert!(options(location).contains(&"Seattle"), "{location}");
    exact(&home, "button", "Search");
    expect(&home, "link", "Furniture (");
    expect(&home, "link", "Portland (");

    // Search with the home page's form: a word, a category and a location.
    v.type_into("searchbox", "Search listings", "sofa", false)
        .await;
    v.choose("Category", "Furniture").await;
    let done = v.click("button", "Search").await;
    assert_eq!(
        path_of(&done.url),
        "/listings?q=sofa&category=furniture&location="
    );
    let results = v.observe().await;
    assert_eq!(results.title, "Furniture matching “sofa” · Swapboard");
    assert_eq!(
        exact(&results, "searchbox", "Search listings")
            .value
            .as_deref(),
        Some("sofa")
    );
    assert!(count(&results, "link", "sofa") >= 1, "{results}");
    // The filter sidebar.
    exact(&results, "spinbutton", "Min price ($)");
    exact(&results, "spinbutton", "Max price ($)");
    let sort = exact(&results, "combobox", "Sort by");
    assert_eq!(
        options(sort),
        ["Newest first", "Price: low to high", "Price: high to low"]
    );
    exact(&results, "button", "Apply filters");
    exact(&results, "link", "Clear all");

    let all = v.open("/listings").await;
    assert_eq!(all.title, "Listings · Swapboard");
    assert_text(&all, "Showing 1–20 of 320");
    let (_, next) = v.seek("link", "Next →").await;
    let done = v.act(Action::Click { id: next }).await;
    assert_eq!(path_of(&done.url), "/listings?page=2");
    assert_text(
        &v.seek_text("Showing 21–40 of 320").await,
        "Showing 21–40 of 320",
    );

    // A listing page, as a guest: the contact form, the save toggle, the phone reveal.
    let listing = v.open("/listing/5100").await;
    assert_eq!(listing.title, "Wooden dog bed · Swapboard");
    expect(&listing, "link", "Pet supplies");
    assert_text(&listing, "$120");
    assert!(
        listing
            .elements
            .iter()
            .any(|e| e.role == "img" && e.name == "Photo of Wooden dog bed"),
        "{listing}"
    );
    let save = exact(&listing, "button", "Save listing");
    assert_eq!(save.checked, Some(false));
    v.act(Action::Click {
        id: save.id.expect("an id"),
    })
    .await;
    let listing = v.observe().await;
    assert_eq!(
        exact(&listing, "button", "Save listing").checked,
        Some(true)
    );
    // A div acting as a button, observed as `clickable`.
    let reveal = exact(&listing, "clickable", "Show phone number");
    v.act(Action::Click {
        id: reveal.id.expect("an id"),
    })
    .await;
    let listing = v.observe().await;
    assert_text(&listing, "Call or text");
    assert_no_text(&listing, "Show phone number");
    let (contact, _) = v.seek("button", "Send message").await;
    exact(&contact, "textbox", "Your name");
    let email = exact(&contact, "textbox", "Your email");
    assert_eq!(email.input_type.as_deref(), Some("email"));
    assert_eq!(
        exact(&contact, "textbox", "Message").value.as_deref(),
        Some("Hi, is this still available?")
    );

    let signin = v.open("/signin").await;
    assert_eq!(signin.title, "Sign in · Swapboard");
    exact(&signin, "textbox", "User name");
    assert!(exact(&signin, "textbox", "Password").is_password());
    exact(&signin, "button", "Sign in");

    // The seller's pages.
    let done = v.fill_sign_in("emma").await;
    assert_eq!(path_of(&done.url), "/");
    v.click("link", "Post a listing").await;
    let form = v.observe().await;
    assert_eq!(form.title, "Post a listing · Swapboard");
    exact(&form, "textbox", "Title");
    let category = exact(&form, "combobox", "Category");
    assert_eq!(category.value.as_deref(), Some("Choose a category"));
    assert_eq!(
        options(category),
        [
            "Choose a category",
            "Furniture",
            "Electronics",
            "Bikes",
            "Cars & Trucks",
            "Housing",
            "Jobs",
            "Pet supplies",
            "Free stuff"
        ]
    );
    exact(&form, "combobox", "Location");
    exact(&form, "textbox", "Price ($)");
    assert_eq!(
        options(exact(&form, "combobox", "Condition")),
        ["Not applicable", "New", "Like new", "Good", "Fair"]
    );
    let image = exact(&form, "textbox", "Image URL");
    assert_eq!(image.input_type.as_deref(), Some("url"));
    exact(&form, "textbox", "Description");
    exact(&form, "button", "Publish listing");

    v.click("link", "My listings").await;
    let mine = v.observe().await;
    assert_eq!(mine.title, "My listings · Swapboard");
    exact(&mine, "link", "Post a new listing");
    exact(&mine, "link", "Curb alert: firewood");

    let missing = v.open("/listing/1").await;
    assert_eq!(missing.title, "Page not found · Swapboard");
    assert_text(&missing, "There is no listing 1. It may have been deleted.");
    assert_text(&missing, "Signed in as emma");
    exact(&missing, "link", "My listings");
    exact(&missing, "link", "Back to the home page");
    v.close().await;
}

#[tokio::test]
async fn classifieds_post_a_listing_with_image_price_and_category_and_it_goes_live() {
    let v = Visit::start(Site::Classifieds).await;
    v.sign_in("emma").await;
    v.click("link", "Post a listing").await;
    let image_url = v.url("/img/l/5100.svg");
    v.type_into("textbox", "Title", "Green velvet armchair", false)
        .await;
    v.choose("Category", "Furniture").await;
    v.choose("Location", "Seattle").await;
    v.type_into("textbox", "Price ($)", "85.50", false).await;
    v.choose("Condition", "Good").await;
    v.type_into("textbox", "Image URL", &image_url, false).await;
    v.type_into(
        "textbox",
        "Description",
        "Comfy chair, pick up only.",
        false,
    )
    .await;
    let filled = v.observe().await;
    assert_eq!(
        exact(&filled, "combobox", "Category").value.as_deref(),
        Some("Furniture")
    );
    assert_eq!(
        exact(&filled, "textbox", "Image URL").value.as_deref(),
        Some(image_url.as_str())
    );
    let done = v.click("button", "Publish listing").await;
    let path = path_of(&done.url);
    assert!(path.ends_with("?posted=1"), "{path}");

    let state = v.state().await;
    let created = &state["listings_created"][0];
    assert_eq!(created["title"], "Green velvet armchair");
    assert_eq!(created["category"], "furniture");
    assert_eq!(created["location"], "seattle");
    assert_eq!(created["price_cents"], 8550);
    assert_eq!(created["condition"], "Good");
    assert_eq!(created["image_url"], image_url.as_str());
    assert_eq!(created["description"], "Comfy chair, pick up only.");
    assert_eq!(created["seller"], "emma");
    assert_eq!(created["deleted"], false);
    let id = created["id"].as_u64().expect("an id");
    assert_eq!(path, format!("/listing/{id}?posted=1"));

    let page = v.observe().await;
    assert_eq!(page.title, "Green velvet armchair · Swapboard");
    assert_text(&page, "Your listing is live.");
    assert_text(&page, "$85.50");
    assert!(
        page.elements
            .iter()
            .any(|e| e.role == "img" && e.name == "Photo of Green velvet armchair"),
        "the picture from the given URL:\n{page}"
    );
    exact(&page, "link", "Furniture");
    exact(&page, "link", "Seattle");
    v.seek("button", "Delete this listing").await;

    // It is found by search and heads the seller's own list.
    v.open("/listings?q=velvet&location=seattle").await;
    let found = v.observe().await;
    exact(&found, "link", "Green velvet armchair");
    v.click("link", "My listings").await;
    let mine = v.observe().await;
    let first = mine
        .elements
        .iter()
        .find(|e| e.role == "link" && e.href.as_deref().is_some_and(|h| h.contains("/listing/")))
        .expect("a listing");
    assert_eq!(first.name, "Green velvet armchair");
    v.close().await;
}

#[tokio::test]
async fn classifieds_contact_the_seller_by_the_listing_form_records_the_message() {
    let v = Visit::start(Site::Classifieds).await;
    v.open("/listing/5100").await;
    v.type_into("textbox", "Your name", "Sam", false).await;
    v.type_into("textbox", "Your email", "sam@example.com", false)
        .await;
    v.type_into("textbox", "Message", "Still available this weekend?", false)
        .await;
    let done = v.click("button", "Send message").await;
    assert_eq!(path_of(&done.url), "/listing/5100?sent=1");

    let page = v.observe().await;
    assert_text(&page, "Your message was sent to the seller.");
    let state = v.state().await;
    let message = &state["messages"][0];
    assert_eq!(message["listing_id"], 5100);
    assert_eq!(message["listing_title"], "Wooden dog bed");
    assert_eq!(message["to"], "zoe");
    assert_eq!(message["name"], "Sam");
    assert_eq!(message["email"], "sam@example.com");
    assert_eq!(message["body"], "Still available this weekend?");
    assert!(message["from_user"].is_null(), "sent by a guest");
    v.close().await;
}

#[tokio::test]
async fn classifieds_delete_own_listing_through_the_confirmation_modal() {
    let v = Visit::start(Site::Classifieds).await;
    let before = v.state().await["listing_count"].as_u64().expect("a count");
    v.sign_in("emma").await;
    v.click("link", "My listings").await;
    let done = v.click("link", "Curb alert: firewood").await;
    let id: u64 = path_of(&done.url)
        .trim_start_matches("/listing/")
        .parse()
        .expect("a listing id");
    let own = v.observe().await;
    assert!(
        lookup(&own, "button", "Send message").is_none(),
        "no contacting oneself"
    );

    v.click("button", "Delete this listing").await;
    let modal = v.observe().await;
    assert_text(
        &modal,
        "Delete “Curb alert: firewood”? This cannot be undone.",
    );
    exact(&modal, "button", "Cancel");
    let done = v
        .act(Action::Click {
            id: dialog_button(&modal, "Delete listing"),
        })
        .await;
    assert_eq!(path_of(&done.url), format!("/my?deleted={id}"));

    let mine = v.observe().await;
    assert_text(&mine, &format!("Listing {id} was deleted."));
    assert!(
        lookup(&mine, "link", "Curb alert: firewood").is_none(),
        "{mine}"
    );
    let state = v.state().await;
    assert_eq!(
        state["listings_deleted"],
        serde_json::json!([{ "id": id, "title": "Curb alert: firewood", "seller": "emma", "seeded": true }])
    );
    assert_eq!(state["listing_count"].as_u64(), Some(before - 1));
    let gone = v.open(&format!("/listing/{id}")).await;
    assert_eq!(gone.title, "Page not found · Swapboard");
    v.close().await;
}

// ---------------------------------------------------------------- forum

#[tokio::test]
async fn forum_pages_render_in_chromium_with_the_controls_a_reader_and_poster_need() {
    let v = Visit::start(Site::Forum).await;

    let home = v.open("/").await;
    assert_eq!(home.title, "Front page · Threadline");
    exact(&home, "button", "Subforums ▾");
    exact(&home, "link", "Create post");
    exact(&home, "searchbox", "Search posts");
    exact(&home, "button", "Search");
    exact(&home, "link", "Sign in");
    expect(&home, "link", "Cooking");
    assert_text(&home, "Popular right now");
    // Icon-only vote arrows, named by aria-label, with their pressed state.
    let up = expect(&home, "button", "Upvote ");
    assert_eq!(up.checked, Some(false));
    expect(&home, "button", "Downvote ");

    let done = v.click("link", "Cooking").await;
    assert_eq!(path_of(&done.url), "/f/cooking");
    let sub = v.observe().await;
    assert_eq!(sub.title, "Cooking · Threadline");
    assert_text(&sub, "Recipes, techniques and kitchen disasters.");
    assert_text(&sub, "Showing 1–20 of 30");
    for tab in ["Hot", "New", "Top"] {
        exact(&sub, "link", tab);
    }
    assert_eq!(
        count(&sub, "link", "Create post"),
        2,
        "the header's and the subforum's"
    );
    expect(&sub, "button", "Upvote ");
    let done = v.click("link", "New").await;
    assert_eq!(path_of(&done.url), "/f/cooking?sort=new");

    let done = v
        .type_into("searchbox", "Search posts", "recipe", true)
        .await;
    assert_eq!(path_of(&done.url), "/search?q=recipe");
    let results = v.observe().await;
    assert_eq!(results.title, "Search: recipe · Threadline");
    assert_text(&results, "Search results for “recipe”");
    assert!(count(&results, "link", "recipe") >= 2, "{results}");

    // A post page, as a guest: votes, comments, the collapse toggle.
    let post = v.open("/post/101").await;
    assert_eq!(post.title, "How do you shoot film at dusk? · Threadline");
    exact(&post, "link", "Photography");
    exact(&post, "button", "Upvote How do you shoot film at dusk?");
    exact(&post, "button", "Downvote How do you shoot film at dusk?");
    assert_text(&post, "4 comments");
    let (post, _) = v.seek("link", "Sign in").await;
    assert!(
        lookup(&post, "textbox", "Add a comment").is_none(),
        "guests cannot comment"
    );
    let (post, toggle) = v.seek("clickable", "[–]").await;
    expect(&post, "button", "Upvote comment by ");
    assert_text(&post, "Underrated post.");
    v.act(Action::Click { id: toggle }).await;
    let collapsed = v.observe().await;
    exact(&collapsed, "clickable", "[+]");
    assert_no_text(&collapsed, "Underrated post.");

    let signin = v.open("/signin").await;
    assert_eq!(signin.title, "Sign in · Threadline");
    exact(&signin, "textbox", "User name");
    assert!(exact(&signin, "textbox", "Password").is_password());
    exact(&signin, "button", "Sign in");

    v.fill_sign_in("emma").await;
    let done = v.click("link", "Create post").await;
    assert_eq!(path_of(&done.url), "/submit");
    let form = v.observe().await;
    assert_eq!(form.title, "Create a post · Threadline");
    let subforum = exact(&form, "combobox", "Subforum");
    assert_eq!(subforum.value.as_deref(), Some("Choose a subforum"));
    assert_eq!(
        options(subforum),
        [
            "Choose a subforum",
            "General",
            "Programming",
            "Gaming",
            "Cooking",
            "Travel",
            "Photography",
            "Books",
            "Fitness"
        ]
    );
    exact(&form, "textbox", "Title");
    exact(&form, "textbox", "Text (optional)");
    exact(&form, "button", "Post");

    let done = v.click("link", "My profile").await;
    assert_eq!(path_of(&done.url), "/u/emma");
    let user = v.observe().await;
    assert_eq!(user.title, "emma · Threadline");
    assert_text(&user, "karma · 3 posts");
    exact(&user, "link", "Unpopular opinion about weekends");
    v.seek_text("Recent comments").await;

    let missing = v.open("/u/nobody").await;
    assert_eq!(missing.title, "Page not found · Threadline");
    assert_text(&missing, "There is no user “nobody”.");
    assert_text(&missing, "Signed in as emma");
    exact(&missing, "link", "Back to the home page");
    v.close().await;
}

/// Signs in and creates a post in Cooking through the submit form; returns its id.
async fn create_post(v: &Visit, title: &str, body: &str) -> u64 {
    v.sign_in("emma").await;
    v.click("link", "Create post").await;
    v.choose("Subforum", "Cooking").await;
    v.type_into("textbox", "Title", title, false).await;
    v.type_into("textbox", "Text (optional)", body, false).await;
    let done = v.click("button", "Post").await;
    let path = path_of(&done.url);
    let id: u64 = path
        .strip_prefix("/post/")
        .and_then(|p| p.strip_suffix("?posted=1"))
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("the new post's page, not {path}"));
    id
}

#[tokio::test]
async fn forum_create_a_post_then_comment_on_it() {
    let v = Visit::start(Site::Forum).await;
    let id = create_post(
        &v,
        "Sourdough starter keeps dying",
        "Fed daily, still flat.",
    )
    .await;
    let page = v.observe().await;
    assert_eq!(page.title, "Sourdough starter keeps dying · Threadline");
    assert_text(&page, "Your post is live.");
    assert_text(&page, "Fed daily, still flat.");
    assert_text(&page, "0 comments");
    exact(&page, "button", "Delete post");
    let state = v.state().await;
    let created = &state["posts_created"][0];
    assert_eq!(created["id"].as_u64(), Some(id));
    assert_eq!(created["subforum"], "cooking");
    assert_eq!(created["author"], "emma");
    assert_eq!(created["title"], "Sourdough starter keeps dying");
    assert_eq!(created["body"], "Fed daily, still flat.");
    assert_eq!(created["score"], 1);

    v.type_into("textbox", "Add a comment", "Try a warmer spot.", false)
        .await;
    let done = v.click("button", "Comment").await;
    assert_eq!(path_of(&done.url), format!("/post/{id}?commented=1"));
    let page = v.observe().await;
    assert_text(&page, "Try a warmer spot.");
    exact(&page, "button", "Upvote comment by emma");
    let state = v.state().await;
    let comment = &state["comments"][0];
    assert_eq!(comment["post_id"].as_u64(), Some(id));
    assert_eq!(comment["author"], "emma");
    assert_eq!(comment["body"], "Try a warmer spot.");

    // The post is listed first under New in its subforum.
    v.open("/f/cooking?sort=new").await;
    let listed = v.observe().await;
    let first = listed
        .elements
        .iter()
        .find(|e| {
            e.role == "link"
                && e.href
                    .as_deref()
                    .is_some_and(|h| h.ends_with(&format!("/post/{id}")))
        })
        .expect("the new post is listed");
    assert_eq!(first.name, "Sourdough starter keeps dying");
    expect(&listed, "link", "1 comment");
    v.close().await;
}

#[tokio::test]
async fn forum_upvote_counts_and_voting_again_takes_it_back() {
    let v = Visit::start(Site::Forum).await;
    v.sign_in("emma").await;
    let post = v.open("/post/101").await;
    let up = "Upvote How do you shoot film at dusk?";
    assert_eq!(exact(&post, "button", up).checked, Some(false));
    assert!(has_text(&post, "-3"), "{post}");

    let done = v.click("button", up).await;
    assert_eq!(path_of(&done.url), "/post/101");
    let voted = v.observe().await;
    assert_eq!(exact(&voted, "button", up).checked, Some(true), "{voted}");
    assert!(has_text(&voted, "-2"), "{voted}");
    assert_eq!(
        v.state().await["votes"],
        serde_json::json!([{ "target": "post", "id": 101, "user": "emma", "value": 1 }])
    );

    v.click("button", up).await;
    let unvoted = v.observe().await;
    assert_eq!(exact(&unvoted, "button", up).checked, Some(false));
    assert!(has_text(&unvoted, "-3"), "{unvoted}");
    assert_eq!(v.state().await["votes"], serde_json::json!([]));

    // A downvote after an upvote replaces it.
    v.click("button", up).await;
    v.click("button", "Downvote How do you shoot film at dusk?")
        .await;
    let down = v.observe().await;
    assert_eq!(exact(&down, "button", up).checked, Some(false));
    assert_eq!(
        exact(&down, "button", "Downvote How do you shoot film at dusk?").checked,
        Some(true)
    );
    assert!(has_text(&down, "-4"), "{down}");
    assert_eq!(v.state().await["votes"][0]["value"], -1);
    v.close().await;
}

#[tokio::test]
async fn forum_delete_own_post_through_the_confirmation_modal() {
    let v = Visit::start(Site::Forum).await;
    let id = create_post(&v, "Cast iron rust help", "").await;
    v.click("button", "Delete post").await;
    let modal = v.observe().await;
    assert_text(
        &modal,
        "Delete your post “Cast iron rust help”? This cannot be undone.",
    );
    assert_eq!(v.state().await["posts_deleted"], serde_json::json!([]));
    let done = v
        .act(Action::Click {
            id: dialog_button(&modal, "Delete post"),
        })
        .await;
    assert_eq!(path_of(&done.url), "/f/cooking?sort=new");

    let listed = v.observe().await;
    assert_eq!(listed.title, "Cooking · Threadline");
    assert!(
        lookup(&listed, "link", "Cast iron rust help").is_none(),
        "{listed}"
    );
    let state = v.state().await;
    assert_eq!(
        state["posts_deleted"],
        serde_json::json!([{
            "id": id, "title": "Cast iron rust help", "author": "emma",
            "subforum": "cooking", "seeded": false
        }])
    );
    assert_eq!(state["posts_created"], serde_json::json!([]));
    let gone = v.open(&format!("/post/{id}")).await;
    assert_eq!(gone.title, "Page not found · Threadline");
    v.close().await;
}

// ---------------------------------------------------------------- modals

/// The button named `name` inside the open confirmation dialog. The page's own controls behind
/// the backdrop are still observed (see `an_open_modal_dialog_hides_the_page_behind_it`), and the
/// dialog is the last thing in the document, so its button is the last one of that name.
fn dialog_button(obs: &Observation, name: &str) -> ElementId {
    obs.elements
        .iter()
        .rev()
        .find(|e| e.role == "button" && e.name == name)
        .and_then(|e| e.id)
        .unwrap_or_else(|| panic!("no dialog button {name:?} in\n{obs}"))
}

#[tokio::test]
async fn an_open_modal_dialog_hides_the_page_behind_it() {
    let v = Visit::start(Site::Forum).await;
    create_post(&v, "Cast iron rust help", "").await;
    v.click("button", "Delete post").await;
    let modal = v.observe().await;
    assert_text(&modal, "Are you sure?");
    // Only the dialog can be acted on, as for a screen reader's aria-modal dialog.
    assert!(
        lookup(&modal, "textbox", "Add a comment").is_none(),
        "the comment box is behind the backdrop:\n{modal}"
    );
    assert_eq!(count(&modal, "button", "Delete post"), 1, "{modal}");
    // Whichever "Delete post" an agent picks, it is the one it can press.
    v.click("button", "Delete post").await;
    assert_eq!(
        v.state().await["posts_deleted"][0]["title"],
        "Cast iron rust help"
    );
    v.close().await;
}

// ---------------------------------------------------------------- sign-in and reset

#[tokio::test]
async fn signing_in_by_the_form_returns_to_the_page_that_asked_and_signing_out_ends_it() {
    let v = Visit::start(Site::Forum).await;
    let done = v
        .act(Action::Goto {
            url: v.url("/submit"),
        })
        .await;
    assert_eq!(path_of(&done.url), "/signin?next=%2Fsubmit");
    assert_text(&v.observe().await, "Please sign in to continue.");

    // A wrong password is refused on the same form, the user name kept.
    v.type_into("textbox", "User name", "emma", false).await;
    let done = v.type_into("textbox", "Password", "emma124", true).await;
    assert_eq!(path_of(&done.url), "/signin");
    let refused = v.observe().await;
    assert_text(&refused, "Wrong user name or password.");
    assert_eq!(
        exact(&refused, "textbox", "User name").value.as_deref(),
        Some("emma")
    );
    assert_eq!(v.state().await["signed_in"], serde_json::json!([]));

    let done = v.type_into("textbox", "Password", "emma123", true).await;
    assert_eq!(path_of(&done.url), "/submit", "back to the page that asked");
    let form = v.observe().await;
    assert_eq!(form.title, "Create a post · Threadline");
    assert_text(&form, "Signed in as emma");
    assert_eq!(v.state().await["signed_in"], serde_json::json!(["emma"]));

    let done = v.click("button", "Sign out").await;
    assert_eq!(path_of(&done.url), "/");
    let out = v.observe().await;
    exact(&out, "link", "Sign in");
    assert_no_text(&out, "Signed in as");
    assert_eq!(v.state().await["signed_in"], serde_json::json!([]));
    v.close().await;
}

/// Changes `site` through the browser, resets it, and checks the state and the pages are the
/// seed's again.
async fn reset_after_a_browser_session(site: Site) {
    let v = Visit::start(site).await;
    let fresh = v.state().await;
    v.sign_in("emma").await;
    // What the reset must undo, and where the page shows it is undone.
    let (path, seeded) = match site {
        Site::Shop => {
            v.open("/search?q=bottle").await;
            v.click("link", "Water Bottle").await;
            let product = v.observe().await;
            let colour = exact(&product, "combobox", "Colour").options[1].clone();
            v.choose("Colour", &colour).await;
            v.click("button", "Add to cart").await;
            ("/cart".to_string(), "Your cart is empty.")
        }
        Site::Classifieds => {
            v.open("/listing/5100").await;
            v.click("button", "Send message").await;
            v.open("/my").await;
            let done = v.click("link", "Curb alert: firewood").await;
            v.click("button", "Delete this listing").await;
            let modal = v.observe().await;
            v.act(Action::Click {
                id: dialog_button(&modal, "Delete listing"),
            })
            .await;
            (path_of(&done.url), "Curb alert: firewood")
        }
        Site::Forum => {
            v.open("/post/101").await;
            v.click("button", "Upvote How do you shoot film at dusk?")
                .await;
            v.type_into("textbox", "Add a comment", "Use a tripod.", false)
                .await;
            v.click("button", "Comment").await;
            ("/post/101".to_string(), "4 comments")
        }
    };
    assert_ne!(
        v.state().await,
        fresh,
        "{site}: the session changed the state"
    );

    v.reset().await;
    assert_eq!(v.state().await, fresh, "{site}: back to the seed state");
    let page = v.open(&path).await;
    assert_text(&page, seeded);
    // The browser's session ended with the reset: its pages are a guest's again.
    exact(&page, "link", "Sign in");
    assert_no_text(&page, "Signed in as");
    v.close().await;
}

#[tokio::test]
async fn shop_reset_restores_the_seed_state_after_a_browser_session() {
    reset_after_a_browser_session(Site::Shop).await;
}

#[tokio::test]
async fn classifieds_reset_restores_the_seed_state_after_a_browser_session() {
    reset_after_a_browser_session(Site::Classifieds).await;
}

#[tokio::test]
async fn forum_reset_restores_the_seed_state_after_a_browser_session() {
    reset_after_a_browser_session(Site::Forum).await;
}

#[tokio::test]
async fn forum_voting_on_a_post_in_a_list_lands_back_on_that_post() {
    let v = Visit::start(Site::Forum).await;
    v.sign_in("emma").await;
    v.open("/f/cooking").await;
    // A post well below the fold: scroll until its arrow is in view.
    let (list, _) = v.seek("link", "Next →").await;
    let up = list
        .elements
        .iter()
        .rev()
        .find(|e| e.role == "button" && e.name.starts_with("Upvote "))
        .expect("an upvote arrow near the bottom");
    let name = up.name.clone();
    let done = v
        .act(Action::Click {
            id: up.id.expect("an id"),
        })
        .await;
    assert!(path_of(&done.url).starts_with("/f/cooking"), "{}", done.url);
    let after = v.observe().await;
    let voted = lookup(&after, "button", &name)
        .unwrap_or_else(|| panic!("the voted post is out of view after voting:\n{after}"));
    assert_eq!(voted.checked, Some(true));
    let votes = v.state().await["votes"].clone();
    assert_eq!(votes[0]["user"], "emma");
    assert_eq!(votes[0]["value"], 1);
    assert_eq!(votes.as_array().map(Vec::len), Some(1));
    v.close().await;
}

#[tokio::test]
async fn forum_subforum_cards_are_named_with_their_parts_apart() {
    let v = Visit::start(Site::Forum).await;
    let home = v.open("/").await;
    let card = expect(&home, "link", "General");
    assert_eq!(
        card.name,
        "General Anything that fits nowhere else. 30 posts"
    );
    v.close().await;
}

#[tokio::test]
async fn shop_cart_quantities_update_and_lines_are_removed_from_the_cart_page() {
    let v = Visit::start(Site::Shop).await;
    for product in ["/product/1004", "/product/1003"] {
        let page = v.open(product).await;
        for select in ["Colour", "Size"] {
            let choice = exact(&page, "combobox", select).options[1].clone();
            v.choose(select, &choice).await;
        }
        v.click("button", "Add to cart").await;
    }
    let cart = v.observe().await;
    assert_eq!(count(&cart, "button", "Remove"), 2, "{cart}");
    let first = v.state().await["cart"][0]["title"]
        .as_str()
        .expect("a title")
        .to_string();

    v.type_into("spinbutton", &format!("Quantity of {first}"), "3", false)
        .await;
    let done = v.click("button", "Update").await;
    assert_eq!(path_of(&done.url), "/cart?updated=1");
    let updated = v.observe().await;
    assert_text(&updated, "Your cart was updated.");
    assert_eq!(
        exact(&updated, "spinbutton", &format!("Quantity of {first}"))
            .value
            .as_deref(),
        Some("3")
    );
    assert_eq!(v.state().await["cart"][0]["qty"], 3);

    v.click("button", "Remove").await;
    let removed = v.observe().await;
    assert_eq!(count(&removed, "button", "Remove"), 1, "{removed}");
    assert!(lookup(&removed, "link", &first).is_none(), "{removed}");
    let state = v.state().await;
    assert_eq!(state["cart"].as_array().map(Vec::len), Some(1));
    assert_ne!(state["cart"][0]["title"], first.as_str());
    v.close().await;
}

/// Prices shown on the page, in cents, top to bottom (`$1,234.50`, `$85/mo`; "Free" is 0).
fn prices(obs: &Observation) -> Vec<u64> {
    obs.elements
        .iter()
        .filter(|e| e.id.is_none())
        .filter_map(|e| {
            if e.name == "Free" {
                return Some(0);
            }
            let digits = e.name.strip_prefix('$')?;
            let number: String = digits
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == ',' || *c == '.')
                .filter(|c| *c != ',')
                .collect();
            let (whole, frac) = number.split_once('.').unwrap_or((&number, "0"));
            Some(whole.parse::<u64>().ok()? * 100 + frac.parse::<u64>().ok()?)
        })
        .collect()
}

#[tokio::test]
async fn shop_sort_by_price_reorders_a_category() {
    let v = Visit::start(Site::Shop).await;
    v.open("/category/electronics").await;
    v.choose("Sort by", "Price: low to high").await;
    let done = v.click("button", "Apply").await;
    assert_eq!(path_of(&done.url), "/category/electronics?sort=price_asc");
    let sorted = v.observe().await;
    assert_eq!(
        exact(&sorted, "combobox", "Sort by").value.as_deref(),
        Some("Price: low to high")
    );
    let shown = prices(&sorted);
    assert!(shown.len() >= 3, "{sorted}");
    assert!(shown.is_sorted(), "{shown:?}");
    v.close().await;
}

#[tokio::test]
async fn classifieds_filters_narrow_by_price_and_sort_the_listings() {
    let v = Visit::start(Site::Classifieds).await;
    v.open("/listings?category=bikes").await;
    v.type_into("spinbutton", "Max price ($)", "300", false)
        .await;
    v.choose("Sort by", "Price: high to low").await;
    let done = v.click("button", "Apply filters").await;
    assert_eq!(
        path_of(&done.url),
        "/listings?q=&category=bikes&location=&min_price=&max_price=300&sort=price_desc"
    );
    let filtered = v.observe().await;
    assert_eq!(filtered.title, "Bikes · Swapboard");
    assert_eq!(
        exact(&filtered, "spinbutton", "Max price ($)")
            .value
            .as_deref(),
        Some("300")
    );
    let shown = prices(&filtered);
    assert!(!shown.is_empty(), "{filtered}");
    assert!(shown.iter().all(|p| *p <= 30_000), "{shown:?}");
    assert!(shown.windows(2).all(|w| w[0] >= w[1]), "{shown:?}");

    v.click("link", "Clear all").await;
    let cleared = v.observe().await;
    assert_text(&cleared, "Showing 1–20 of 320");
    v.close().await;
}
