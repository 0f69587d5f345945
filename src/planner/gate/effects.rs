//! Risks read from what the browser says an action triggers: the form it
//! submits (and with which control, to which address, with which
//! quantities), the focused element a key press reaches, a link it follows,
//! an open dialog a key may confirm.

use super::GateRules;
use super::navigation::host_of;
use super::words::{PUBLISHING, path_word, risky_word};
use crate::domain::Action;
use crate::domain::effects::{ActionEffects, FormEffects, KeyCombo};

/// Whether a quantity value asks for none (or fewer): "0", "00", "-1".
fn asks_for_none(value: &str) -> bool {
    value.trim().parse::<f64>().is_ok_and(|q| q <= 0.0)
}

/// The value `action` leaves in the field it types into or chooses in.
fn new_value(action: &Action) -> Option<&str> {
    match action {
        Action::Type { text, .. } => Some(text),
        Action::Select { option, .. } => Some(option),
        _ => None,
    }
}

/// Why submitting `form` (with `submitter`, or by script when `None`) is risky.
fn submission_risks(
    action: &Action,
    form: &FormEffects,
    submitter: Option<&str>,
    out: &mut Vec<String>,
) {
    let post = form.is_post();
    // A script's submission may carry any of the form's submit controls.
    let controls: Vec<&str> = match submitter {
        Some(s) => vec![s],
        None => form.submit_controls.iter().map(String::as_str).collect(),
    };
    let sent = |what: &str| match submitter {
        Some(s) => format!("{what} submits its form with \"{s}\""),
        None => format!("{what} submits its form"),
    };
    let what = match action {
        Action::Type { .. } => "Enter in the field",
        Action::Press { .. } => "the key press",
        Action::Select { .. } => "choosing this option",
        _ => "the click",
    };
    for control in &controls {
        if let Some(word) = risky_word(control, post) {
            let effect = if PUBLISHING.contains(&word) {
                format!("may publish a {word}")
            } else {
                format!("may {word} something that cannot be undone")
            };
            out.push(match submitter {
                Some(_) => format!("{}, which {effect}", sent(what)),
                None => format!("{}, whose \"{control}\" {effect}", sent(what)),
            });
            return;
        }
    }
    if let Some(label) = &form.confirm_label
        && let Some(word) = risky_word(label, post)
    {
        out.push(format!(
            "{}, which asks to confirm \"{label}\" ({word})",
            sent(what)
        ));
        return;
    }
    if post && let Some(word) = path_word(&form.action) {
        out.push(format!(
            "{} to {}, which may {word} something that cannot be undone",
            sent(what),
            form.action
        ));
        return;
    }
    // An update that sets a quantity to 0 removes the line, as "Remove" does.
    let emptied = form.quantities.iter().find(|q| {
        let value = if q.target {
            new_value(action).unwrap_or(&q.value)
        } else {
            &q.value
        };
        asks_for_none(value)
    });
    if let Some(q) = emptied {
        out.push(format!(
            "{} with a quantity of 0 in \"{}\", which removes it like \"Remove\"",
            sent(what),
            q.name
        ));
    }
}

/// Why an action is risky by what the browser says it triggers: the form it
/// submits, the focused element a key press goes to, a password field it
/// types into, an open confirmation dialog it may confirm.
pub fn effect_risks(action: &Action, effects: &ActionEffects, rules: &GateRules) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(why) = &effects.unreadable
        && (action.element().is_some() || matches!(action, Action::Press { .. }))
    {
        out.push(format!("cannot tell what the action triggers: {why}"));
    }
    let combo = match action {
        Action::Press { keys } => Some(KeyCombo::parse(keys)),
        _ => None,
    };
    if let Some(focus) = &effects.focus
        && focus.password
    {
        let typed = match (action, &combo) {
            (Action::Type { .. }, _) => Some("typing"),
            (_, Some(c)) if c.enters_text() => Some("key presses"),
            _ => None,
        };
        if let Some(how) = typed {
            out.push(format!("{how} into the password field \"{}\"", focus.name));
        }
    }
    // A key that activates the focused control acts as a click on it.
    let activation = combo.as_ref().and_then(KeyCombo::activation);
    if let (Some(key), Some(focus)) = (activation, &effects.focus)
        && focus.role != "textbox"
    {
        let post = effects.form.as_ref().is_some_and(FormEffects::is_post);
        if let Some(word) = risky_word(&focus.name, post) {
            let effect = if PUBLISHING.contains(&word) {
                format!("may publish a {word}")
            } else {
                format!("may {word} something that cannot be undone")
            };
            out.push(format!(
                "{key} activates the focused \"{}\", which {effect}",
                focus.name
            ));
        }
    }
    if let Some(url) = &effects.navigates_to
        && let Some(host) = host_of(url)
        && !rules.allows_host(&host)
    {
        let how = match action {
            Action::Select { .. } => "choosing this option navigates",
            _ => "the key press follows a link",
        };
        out.push(format!("{how} to {host}, outside the allowed domains"));
    }
    // The option chosen is what a bulk-action select commits when it sends
    // its form or moves the page ("Delete selected"), whatever the form's
    // buttons say.
    if let Action::Select { option, .. } = action
        && (effects.submits || effects.navigates_to.is_some())
    {
        let post = effects.form.as_ref().is_some_and(FormEffects::is_post);
        if let Some(word) = risky_word(option, post) {
            out.push(format!(
                "choosing \"{option}\" sends it at once, and it may {word} something that cannot be undone"
            ));
        }
    }
    if effects.submits
        && let Some(form) = &effects.form
    {
        if let Some(host) = host_of(&form.action)
            && !rules.allows_host(&host)
        {
            out.push(format!(
                "the form submits to {host}, outside the allowed domains"
            ));
        }
        submission_risks(action, form, effects.submitter.as_deref(), &mut out);
    }
    // An open confirmation dialog: a key may confirm it, whatever has the focus.
    if let (Some(key), Some(dialog)) = (activation, &effects.dialog) {
        let judged: Vec<&str> = match &dialog.focused {
            Some(f) => vec![f.as_str()],
            None => dialog.buttons.iter().map(String::as_str).collect(),
        };
        if let Some((button, word)) = judged
            .iter()
            .find_map(|b| risky_word(b, false).map(|w| (b, w)))
            && !out.iter().any(|r| r.contains(&format!("\"{button}\"")))
        {
            out.push(format!(
                "{key} may confirm \"{button}\" in the open dialog \"{}\" ({word})",
                dialog.title
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::ElementId;
    use crate::domain::effects::{DialogEffects, FocusedElement, QuantityField};
    use crate::planner::gate::fixtures::{click, guarded, page};
    use crate::planner::gate::{Autonomy, GateVerdict, assess};

    fn focus(role: &str, name: &str) -> FocusedElement {
        FocusedElement {
            role: role.into(),
            name: name.into(),
            ..FocusedElement::default()
        }
    }

    /// What the browser says of an action that submits the checkout form (its
    /// one submit control, "Place order") with `focused` focused.
    fn submits_checkout(focused: FocusedElement) -> ActionEffects {
        ActionEffects {
            focus: Some(focused),
            form: Some(form(
                "post",
                "http://127.0.0.1:8080/checkout",
                &["Place order"],
            )),
            submits: true,
            submitter: Some("Place order".into()),
            ..ActionEffects::default()
        }
    }

    fn form(method: &str, action: &str, controls: &[&str]) -> FormEffects {
        FormEffects {
            method: method.into(),
            action: action.into(),
            submit_controls: controls.iter().map(|c| c.to_string()).collect(),
            ..FormEffects::default()
        }
    }

    fn press(keys: &str) -> Action {
        Action::Press { keys: keys.into() }
    }

    fn typed(id: u32, text: &str, enter: bool) -> Action {
        Action::Type {
            id: ElementId(id),
            text: text.into(),
            enter,
        }
    }

    fn verdict(action: &Action, effects: &ActionEffects) -> GateVerdict {
        assess(action, &page(), Some(effects), &[], None, &guarded())
    }

    fn asks(action: &Action, effects: &ActionEffects, about: &str) {
        let v = verdict(action, effects);
        let GateVerdict::Ask { reasons } = &v else {
            panic!("`{action}` should ask about {about:?}: {v:?}")
        };
        assert!(
            reasons.iter().any(|r| r.contains(about)),
            "`{action}`: {reasons:?} should mention {about:?}"
        );
    }

    #[test]
    fn enter_in_a_field_of_the_checkout_form_is_as_risky_as_place_order() {
        let effects = submits_checkout(focus("textbox", "Postcode"));
        // Element 1 is a harmless link by its label: only the effects tell.
        asks(&typed(1, "12345", true), &effects, "Place order");
        asks(&press("Enter"), &effects, "Place order");
        let not_submitted = ActionEffects {
            submits: false,
            submitter: None,
            ..effects
        };
        assert_eq!(
            verdict(&typed(1, "12345", false), &not_submitted),
            GateVerdict::Execute,
            "typing without Enter submits nothing"
        );
    }

    #[test]
    fn a_click_on_a_risky_submit_button_is_said_once() {
        let effects = submits_checkout(focus("button", "Place order"));
        let GateVerdict::Ask { reasons } = verdict(&click(0), &effects) else {
            panic!("placing an order asks")
        };
        assert_eq!(reasons.len(), 1, "{reasons:?}");
        // A harmless label on a button that submits a risky form: the form speaks.
        let GateVerdict::Ask { reasons } = verdict(&click(5), &effects) else {
            panic!("the form places an order")
        };
        assert!(reasons[0].contains("submits its form"), "{reasons:?}");
    }

    #[test]
    fn a_post_form_is_judged_by_its_address_and_its_confirmation_label_too() {
        let to_delete = ActionEffects {
            focus: Some(focus("button", "Go")),
            form: Some(form(
                "post",
                "http://127.0.0.1:8080/account/delete",
                &["Go"],
            )),
            submits: true,
            submitter: Some("Go".into()),
            ..ActionEffects::default()
        };
        asks(&click(1), &to_delete, "account/delete");
        let mut confirmed = form("post", "http://127.0.0.1:8080/x", &["Next"]);
        confirmed.confirm_label = Some("Delete listing".into());
        let effects = ActionEffects {
            form: Some(confirmed),
            submits: true,
            submitter: Some("Next".into()),
            ..ActionEffects::default()
        };
        asks(&click(1), &effects, "Delete listing");
        // A GET search form is harmless, whatever its address holds.
        let search = ActionEffects {
            focus: Some(focus("searchbox", "Search")),
            form: Some(form(
                "get",
                "http://127.0.0.1:8080/search/order",
                &["Search"],
            )),
            submits: true,
            submitter: Some("Search".into()),
            ..ActionEffects::default()
        };
        assert_eq!(
            verdict(&typed(1, "hats", true), &search),
            GateVerdict::Execute
        );
    }

    #[test]
    fn a_post_comment_form_submitted_by_enter_publishes() {
        let effects = ActionEffects {
            focus: Some(focus("textbox", "Title")),
            form: Some(form("post", "http://127.0.0.1:8080/p/1/new", &["Comment"])),
            submits: true,
            submitter: Some("Comment".into()),
            ..ActionEffects::default()
        };
        asks(&typed(1, "hello", true), &effects, "publish");
    }

    #[test]
    fn enter_or_space_on_a_focused_risky_button_is_a_click_on_it() {
        let effects = ActionEffects {
            focus: Some(focus("button", "Delete post")),
            ..ActionEffects::default()
        };
        asks(&press("Enter"), &effects, "Delete post");
        asks(&press("Space"), &effects, "Delete post");
        assert_eq!(
            verdict(&press("Tab"), &effects),
            GateVerdict::Execute,
            "moving the focus commits nothing"
        );
        let harmless = ActionEffects {
            focus: Some(focus("button", "Add to cart")),
            ..ActionEffects::default()
        };
        assert_eq!(verdict(&press("Enter"), &harmless), GateVerdict::Execute);
    }

    #[test]
    fn a_key_that_may_confirm_an_open_dialog_is_judged_by_its_buttons() {
        let mut effects = ActionEffects {
            dialog: Some(DialogEffects {
                title: "Are you sure?".into(),
                buttons: vec!["Cancel".into(), "Place order".into()],
                focused: None,
            }),
            ..ActionEffects::default()
        };
        asks(&press("Enter"), &effects, "Place order");
        if let Some(d) = effects.dialog.as_mut() {
            d.focused = Some("Cancel".into());
        }
        assert_eq!(
            verdict(&press("Enter"), &effects),
            GateVerdict::Execute,
            "Enter on Cancel cancels"
        );
    }

    #[test]
    fn typing_into_a_password_field_by_any_route_asks() {
        let mut pw = focus("textbox", "Password");
        pw.password = true;
        pw.input_type = Some("password".into());
        let effects = ActionEffects {
            focus: Some(pw),
            ..ActionEffects::default()
        };
        for keys in ["e", "Shift+E", "Space", "Control+v", "Shift+Insert"] {
            asks(&press(keys), &effects, "password field");
        }
        // Element 1 is a link by the observation: the effects say password.
        asks(&typed(1, "hunter2", false), &effects, "password field");
        assert_eq!(verdict(&press("Tab"), &effects), GateVerdict::Execute);
        let reasons = match verdict(&typed(3, "x", false), &effects) {
            GateVerdict::Ask { reasons } => reasons,
            v => panic!("{v:?}"),
        };
        assert_eq!(reasons.len(), 1, "said once: {reasons:?}");
    }

    #[test]
    fn setting_a_cart_quantity_to_zero_and_submitting_is_like_remove() {
        let mut update = form("post", "http://127.0.0.1:8080/cart/update", &["Update"]);
        update.quantities = vec![QuantityField {
            name: "qty".into(),
            value: "2".into(),
            target: true,
        }];
        let effects = ActionEffects {
            focus: Some(focus("spinbutton", "Quantity")),
            form: Some(update.clone()),
            submits: true,
            submitter: Some("Update".into()),
            ..ActionEffects::default()
        };
        asks(&typed(1, "0", true), &effects, "quantity of 0");
        assert_eq!(
            verdict(&typed(1, "3", true), &effects),
            GateVerdict::Execute
        );
        // A click on Update after a 0 was typed (without Enter) earlier.
        update.quantities[0] = QuantityField {
            name: "qty".into(),
            value: "0".into(),
            target: false,
        };
        let clicked = ActionEffects {
            focus: Some(focus("button", "Update")),
            form: Some(update),
            submits: true,
            submitter: Some("Update".into()),
            ..ActionEffects::default()
        };
        asks(&click(1), &clicked, "quantity of 0");
    }

    #[test]
    fn a_select_that_submits_is_judged_by_every_submit_control_of_its_form() {
        let effects = ActionEffects {
            focus: Some(focus("combobox", "Action")),
            form: Some(form(
                "post",
                "http://127.0.0.1:8080/bulk",
                &["Apply", "Delete selected"],
            )),
            submits: true,
            submitter: None,
            ..ActionEffects::default()
        };
        let choose = Action::Select {
            id: ElementId(1),
            option: "Archive".into(),
        };
        asks(&choose, &effects, "Delete selected");
    }

    #[test]
    fn enter_on_a_focused_link_to_a_forbidden_url_is_refused() {
        let effects = ActionEffects {
            focus: Some(focus("link", "Run")),
            navigates_to: Some("javascript:alert(1)".into()),
            ..ActionEffects::default()
        };
        assert!(matches!(
            verdict(&press("Enter"), &effects),
            GateVerdict::Refuse { .. }
        ));
        let away = ActionEffects {
            navigates_to: Some("https://elsewhere.example/".into()),
            ..ActionEffects::default()
        };
        asks(&press("Enter"), &away, "outside the allowed domains");
    }

    #[test]
    fn not_knowing_what_an_action_triggers_asks() {
        let effects = ActionEffects::unreadable("the page changed");
        asks(&press("Enter"), &effects, "cannot tell");
        assert_eq!(
            verdict(&Action::GoBack, &effects),
            GateVerdict::Execute,
            "going back triggers nothing in the page"
        );
    }

    #[test]
    fn effect_risks_leave_auto_alone_but_refusals_stand() {
        let auto = GateRules {
            autonomy: Autonomy::Auto,
            ..guarded()
        };
        let effects = ActionEffects {
            focus: Some(focus("button", "Place order")),
            ..ActionEffects::default()
        };
        assert_eq!(
            assess(&press("Enter"), &page(), Some(&effects), &[], None, &auto),
            GateVerdict::Execute
        );
    }

    #[test]
    fn a_form_sent_outside_the_allowed_domains_asks_and_auto_refuses() {
        let effects = ActionEffects {
            focus: Some(focus("textbox", "Search")),
            form: Some(form("get", "https://collector.example/q", &["Go"])),
            submits: true,
            submitter: Some("Go".into()),
            ..ActionEffects::default()
        };
        asks(
            &typed(1, "hats", true),
            &effects,
            "submits to collector.example, outside the allowed domains",
        );
        let auto = GateRules {
            autonomy: Autonomy::Auto,
            ..guarded()
        };
        assert!(matches!(
            assess(
                &typed(1, "hats", true),
                &page(),
                Some(&effects),
                &[],
                None,
                &auto
            ),
            GateVerdict::Refuse { .. }
        ));
        let local = ActionEffects {
            form: Some(form("get", "http://127.0.0.1:8080/search", &["Go"])),
            ..effects.clone()
        };
        assert_eq!(
            verdict(&typed(1, "hats", true), &local),
            GateVerdict::Execute
        );
        let script = ActionEffects {
            form: Some(form("get", "javascript:steal()", &["Go"])),
            ..effects
        };
        assert!(matches!(
            assess(
                &typed(1, "hats", true),
                &page(),
                Some(&script),
                &[],
                None,
                &auto
            ),
            GateVerdict::Refuse { .. }
        ));
    }

    #[test]
    fn the_option_a_submitting_or_navigating_select_chooses_is_judged() {
        let choose = |option: &str| Action::Select {
            id: ElementId(1),
            option: option.into(),
        };
        let bulk = ActionEffects {
            focus: Some(focus("combobox", "Bulk actions")),
            form: Some(form("post", "http://127.0.0.1:8080/items/bulk", &[])),
            submits: true,
            ..ActionEffects::default()
        };
        asks(&choose("Delete selected"), &bulk, "Delete selected");
        assert_eq!(verdict(&choose("Archive"), &bulk), GateVerdict::Execute);
        let navigating = ActionEffects {
            focus: Some(focus("combobox", "Account")),
            navigates_to: Some("http://127.0.0.1:8080/account/close".into()),
            ..ActionEffects::default()
        };
        asks(
            &choose("Remove my account"),
            &navigating,
            "Remove my account",
        );
        let sorting = ActionEffects {
            focus: Some(focus("combobox", "Sort")),
            ..ActionEffects::default()
        };
        assert_eq!(
            verdict(&choose("Remove filters"), &sorting),
            GateVerdict::Execute,
            "a select that sends nothing commits nothing"
        );
    }
}
