//! The page and the rules the gate's tests judge actions against.

use super::{Autonomy, GateRules};
use crate::domain::{Action, Element, ElementId, Observation};

pub(super) fn el(id: u32, role: &str, name: &str) -> Element {
    Element {
        id: Some(ElementId(id)),
        role: role.into(),
        name: name.into(),
        ..Element::default()
    }
}

pub(super) fn page() -> Observation {
    let mut link = el(2, "link", "Partner site");
    link.href = Some("https://elsewhere.example/x".into());
    let mut pw = el(3, "textbox", "Password");
    pw.input_type = Some("password".into());
    let mut file = el(4, "link", "Local");
    file.href = Some("file:///etc/passwd".into());
    Observation {
        url: "http://127.0.0.1:8080/checkout".into(),
        elements: vec![
            el(0, "button", "Place order"),
            el(1, "link", "Electronics"),
            link,
            pw,
            file,
            el(5, "button", "Add to cart"),
        ],
        ..Observation::default()
    }
}

pub(super) fn guarded() -> GateRules {
    GateRules::for_start(Autonomy::Guarded, "http://127.0.0.1:8080/", &[])
}

pub(super) fn click(id: u32) -> Action {
    Action::Click { id: ElementId(id) }
}
