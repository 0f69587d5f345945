//! Executed actions as the history shows them: each with the element it acted
//! on, as that element was when the action ran.
//!
//! Ids are renumbered on every observation, so a bare `click [12]` in the
//! history may name another element of the current page. The described form
//! (`click [12] where [12] is [link] [Electronics]`, as VisualWebArena writes
//! it) keeps what was clicked; the target's role, name and place also tell a
//! repeated action from the same id on a new page.

use std::fmt;

use serde::{Deserialize, Serialize};

use super::action::{Action, ElementId};
use super::observation::Observation;

/// The element an executed action acted on, as seen when it ran.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Target {
    pub role: String,
    pub name: String,
    /// The address of the page it was on.
    pub page: String,
    /// Its rank among the page's elements with the same role and name (0 for
    /// the first), so two "Add to cart" buttons of one page stay apart while
    /// layout, scrolling and renumbering do not move it.
    pub rank: usize,
}

impl Target {
    /// The element `id` of `obs`, if the observation has it.
    pub fn of(obs: &Observation, id: ElementId) -> Option<Target> {
        let at = obs.elements.iter().position(|e| e.id == Some(id))?;
        let element = &obs.elements[at];
        let name = one_line(&element.name);
        let rank = obs.elements[..at]
            .iter()
            .filter(|e| e.id.is_some() && e.role == element.role && one_line(&e.name) == name)
            .count();
        Some(Target {
            role: element.role.clone(),
            name,
            page: obs.url.clone(),
            rank,
        })
    }
}

/// An action that was executed, with its target when it acts on an element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Executed {
    pub action: Action,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<Target>,
}

impl Executed {
    /// `action` as executed on the page `obs`.
    pub fn on(action: &Action, obs: &Observation) -> Executed {
        Executed {
            action: action.clone(),
            target: action.element().and_then(|id| Target::of(obs, id)),
        }
    }

    /// Whether `other` repeats this one: the same kind and arguments on the
    /// same element (role, name and place), whatever id it had. An action on
    /// no element repeats only the identical action.
    pub fn repeats(&self, other: &Executed) -> bool {
        match (&self.target, &other.target) {
            (Some(a), Some(b)) => a == b && without_id(&self.action) == without_id(&other.action),
            (None, None) => self.action == other.action,
            _ => false,
        }
    }
}

/// The action with its element id zeroed, so only kind and arguments compare.
fn without_id(action: &Action) -> Action {
    let none = ElementId(0);
    match action.clone() {
        Action::Click { .. } => Action::Click { id: none },
        Action::Hover { .. } => Action::Hover { id: none },
        Action::Type { text, enter, .. } => Action::Type {
            id: none,
            text,
            enter,
        },
        Action::Select { option, .. } => Action::Select { id: none, option },
        other => other,
    }
}

impl fmt::Display for Executed {
    /// `click [12] where [12] is [link] [Electronics]`; an action on no
    /// element (or one the page did not list) is its canonical text.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.action)?;
        if let (Some(id), Some(t)) = (self.action.element(), &self.target) {
            write!(f, " where [{id}] is [{}] [{}]", t.role, t.name)?;
        }
        Ok(())
    }
}

/// Names come from page text; one history line is one line.
fn one_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Element;

    fn page(url: &str, elements: &[(u32, &str, &str)]) -> Observation {
        Observation {
            url: url.into(),
            elements: elements
                .iter()
                .map(|&(id, role, name)| Element {
                    id: Some(ElementId(id)),
                    role: role.into(),
                    name: name.into(),
                    ..Element::default()
                })
                .collect(),
            ..Observation::default()
        }
    }

    #[test]
    fn history_lines_name_the_target_as_it_was() {
        let obs = page(
            "http://shop/",
            &[(12, "link", "Electronics"), (5, "searchbox", "Search")],
        );
        let click = Executed::on(&Action::Click { id: ElementId(12) }, &obs);
        assert_eq!(
            click.to_string(),
            "click [12] where [12] is [link] [Electronics]"
        );
        let typed = Executed::on(
            &Action::Type {
                id: ElementId(5),
                text: "laptop".into(),
                enter: true,
            },
            &obs,
        );
        assert_eq!(
            typed.to_string(),
            "type [5] [laptop] [1] where [5] is [searchbox] [Search]"
        );
        let scroll = Executed::on(
            &Action::Scroll {
                direction: crate::domain::ScrollDirection::Down,
            },
            &obs,
        );
        assert_eq!(scroll.to_string(), "scroll [down]");
        let missing = Executed::on(&Action::Hover { id: ElementId(99) }, &obs);
        assert_eq!(missing.to_string(), "hover [99]", "no target, no claim");
    }

    #[test]
    fn the_same_id_on_a_renumbered_page_is_not_a_repeat() {
        let a = page("http://shop/a", &[(0, "link", "Phones")]);
        let b = page("http://shop/b", &[(0, "link", "Laptops")]);
        let click = Action::Click { id: ElementId(0) };
        assert!(!Executed::on(&click, &a).repeats(&Executed::on(&click, &b)));
    }

    #[test]
    fn the_same_element_under_another_id_is_a_repeat() {
        let before = page("http://shop/", &[(3, "button", "Add to cart")]);
        let after = page(
            "http://shop/",
            &[(0, "link", "Cart (1)"), (4, "button", "Add to cart")],
        );
        let first = Executed::on(&Action::Click { id: ElementId(3) }, &before);
        let again = Executed::on(&Action::Click { id: ElementId(4) }, &after);
        assert!(first.repeats(&again));
        let hover = Executed::on(&Action::Hover { id: ElementId(4) }, &after);
        assert!(!first.repeats(&hover), "another kind is another action");
    }

    #[test]
    fn arguments_and_rank_tell_actions_apart() {
        let obs = page(
            "http://shop/",
            &[(1, "button", "Add to cart"), (2, "button", "Add to cart")],
        );
        let first = Executed::on(&Action::Click { id: ElementId(1) }, &obs);
        let second = Executed::on(&Action::Click { id: ElementId(2) }, &obs);
        assert!(
            !first.repeats(&second),
            "the second button is another element"
        );
        let typed = |text: &str| {
            Executed::on(
                &Action::Type {
                    id: ElementId(1),
                    text: text.into(),
                    enter: true,
                },
                &obs,
            )
        };
        assert!(typed("a").repeats(&typed("a")));
        assert!(!typed("a").repeats(&typed("b")));
    }
}
