//! Observation of the widget patterns found on pages we did not write
//! (benchmark sites): controls nested in clickable containers, ARIA
//! composite widgets, multiple selects and the kinds of text field. Each
//! case is a page of our own under tests/fixtures, in a real Chromium.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failed unwrap is how a test fails

use crate::common;

use common::{find, fixture_server, has_text, launch, observe};
use dreamscope::browser::Browser;
use dreamscope::domain::{Action, Element, ElementId, Observation};

/// The interactive element with this role whose name is exactly `name`.
fn named<'a>(obs: &'a Observation, role: &str, name: &str) -> &'a Element {
    obs.elements
        .iter()
        .find(|e| e.id.is_some() && e.role == role && e.name == name)
        .unwrap_or_else(|| panic!("no [{role}] named exactly {name:?} in\n{obs}"))
}

fn has_link(obs: &Observation, name: &str) -> bool {
    obs.elements
        .iter()
        .any(|e| e.role == "link" && e.name == name)
}

fn line_of(obs: &Observation, id: ElementId) -> String {
    obs.element(id).map(|e| e.to_string()).unwrap_or_default()
}

#[tokio::test]
async fn controls_inside_a_clickable_container_get_their_own_ids() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/nested_widgets.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;

    // The clickable list item keeps an id, named by its own text only.
    let folder = named(&obs, "clickable", "Projects folder");
    // The tree inside it: every item has an id and its own name.
    let alpha = named(&obs, "treeitem", "Alpha");
    assert_eq!(alpha.expanded, Some(true), "{obs}");
    let notes = named(&obs, "treeitem", "Alpha notes");
    assert_eq!(named(&obs, "treeitem", "Beta").expanded, Some(false));
    assert_eq!(notes.expanded, None, "a leaf neither opens nor closes");
    // The menu's items inherit its pointer cursor and are still told apart.
    named(&obs, "clickable", "Account menu");
    named(&obs, "menuitem", "Profile");
    named(&obs, "menuitem", "Sign out");
    // A clickable card holding a link and a button.
    named(&obs, "clickable", "Card headline");
    named(&obs, "link", "Read more");
    named(&obs, "button", "Save card");
    // An option that is only a link is one item, named by the link.
    named(&obs, "option", "Suggested trail shoes");
    assert!(
        !has_link(&obs, "Suggested trail shoes"),
        "the link is not listed twice\n{obs}"
    );
    // A wrapper without words around two buttons: the buttons, no nameless line.
    named(&obs, "button", "Zoom in");
    named(&obs, "button", "Zoom out");
    assert!(
        !obs.elements
            .iter()
            .any(|e| e.id.is_some() && e.name.is_empty()),
        "{obs}"
    );
    // Document order: the container before what it holds.
    assert!(folder.id < alpha.id && alpha.id < notes.id, "{obs}");
    // Nothing nested is said twice as static text.
    assert!(
        !obs.elements
            .iter()
            .any(|e| e.id.is_none() && e.name.contains("Alpha")),
        "{obs}"
    );

    // The nested item is the one clicked, not its container.
    browser
        .execute(&Action::Click {
            id: notes.id.unwrap(),
        })
        .await
        .unwrap();
    let after = observe(&browser).await;
    assert!(has_text(&after, "notes opened"), "{after}");
    browser.close().await.unwrap();
}

#[tokio::test]
async fn aria_composite_widgets_list_their_items_even_when_the_box_is_focusable() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/aria_widgets.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;

    for (role, name) in [
        ("option", "Red"),
        ("option", "Green"),
        ("menuitem", "Copy"),
        ("menuitem", "Paste"),
        ("treeitem", "Inbox"),
        ("treeitem", "Archive"),
        ("treeitem", "Archive 2025"),
        ("treeitem", "Drafts"),
        ("row", "Order 1001 Shipped"),
        ("row", "Order 1002 Pending"),
        ("option", "Small"),
        ("option", "Large"),
    ] {
        named(&obs, role, name);
    }
    // The containers themselves are not items: no id for the listbox,
    // the menu, the tree or the grid.
    for role in ["listbox", "menu", "tree", "grid"] {
        assert!(
            !obs.elements.iter().any(|e| e.role == role),
            "[{role}] listed in\n{obs}"
        );
    }
    // The focusable dropdown wrapper is named by its own text.
    named(&obs, "clickable", "Choose a size");

    let inbox = find(&obs, "treeitem", "Inbox");
    assert_eq!(
        line_of(&obs, inbox),
        format!("[{inbox}] [treeitem] [Inbox] expanded: false")
    );
    let archive = named(&obs, "treeitem", "Archive").id.unwrap();
    assert_eq!(
        line_of(&obs, archive),
        format!("[{archive}] [treeitem] [Archive] expanded: true")
    );
    assert_eq!(named(&obs, "treeitem", "Drafts").expanded, None);
    browser.close().await.unwrap();
}

#[tokio::test]
async fn select_on_a_multiple_select_toggles_the_option_and_the_selection_is_listed() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/fields.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let toppings = find(&obs, "listbox", "Toppings");
    assert_eq!(obs.element(toppings).unwrap().selected, vec!["Olives"]);
    assert!(
        line_of(&obs, toppings).contains(" selected: \"Olives\""),
        "{}",
        line_of(&obs, toppings)
    );

    let select = |option: &str| Action::Select {
        id: toppings,
        option: option.into(),
    };
    browser.execute(&select("cheese")).await.unwrap();
    let obs = observe(&browser).await;
    let el = obs.element(toppings).unwrap();
    assert_eq!(
        el.selected,
        vec!["Cheese", "Olives"],
        "added, in page order"
    );
    assert!(
        has_text(&obs, "Chosen: Cheese + Olives"),
        "change fired\n{obs}"
    );
    assert!(
        el.to_string()
            .contains(" selected: \"Cheese\" | \"Olives\""),
        "{el}"
    );

    // A second select of a chosen option takes it out again.
    browser.execute(&select("Olives")).await.unwrap();
    let obs = observe(&browser).await;
    assert_eq!(obs.element(toppings).unwrap().selected, vec!["Cheese"]);
    assert!(has_text(&obs, "Chosen: Cheese"), "{obs}");
    browser.execute(&select("Cheese")).await.unwrap();
    let obs = observe(&browser).await;
    let el = obs.element(toppings).unwrap();
    assert!(el.selected.is_empty(), "{el}");
    assert!(!el.to_string().contains("selected:"), "{el}");
    assert!(has_text(&obs, "Chosen: nothing"), "{obs}");

    // A disabled option is refused as in a single select.
    let err = browser.execute(&select("Anchovies")).await.unwrap_err();
    assert!(err.to_string().contains("disabled"), "{err}");
    browser.close().await.unwrap();
}

#[tokio::test]
async fn the_text_form_tells_the_kinds_of_field_apart() {
    let server = fixture_server().await;
    let browser = launch().await;
    browser
        .goto(&server.url("/fixtures/fields.html"))
        .await
        .unwrap();
    let obs = observe(&browser).await;
    let line = |role: &str, name: &str| line_of(&obs, find(&obs, role, name));
    let tail = |role: &str, name: &str| {
        let l = line(role, name);
        l.split_once("] ")
            .map(|(_, rest)| rest.to_string())
            .unwrap_or(l)
    };
    assert_eq!(
        tail("textbox", "Full name"),
        "[textbox] [Full name] type: text"
    );
    assert_eq!(
        tail("textbox", "Email address"),
        "[textbox] [Email address] type: email"
    );
    assert_eq!(
        tail("searchbox", "Find posts"),
        "[searchbox] [Find posts] type: search"
    );
    assert_eq!(tail("textbox", "Phone"), "[textbox] [Phone] type: tel");
    assert_eq!(
        tail("textbox", "Plain input"),
        "[textbox] [Plain input] type: text",
        "an input without a type is a text field"
    );
    assert_eq!(tail("textbox", "Message"), "[textbox] [Message] multiline");
    let message = obs.element(find(&obs, "textbox", "Message")).unwrap();
    assert!(message.multiline && message.input_type.is_none());
    // The JSON says the same.
    let json = serde_json::to_value(message).unwrap();
    assert_eq!(json["multiline"], true);
    browser.close().await.unwrap();
}
