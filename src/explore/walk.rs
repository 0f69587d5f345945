//! The random walk's next interaction (WebDreamer §3.2, appendix C): an
//! interaction type drawn from a mix, then an element of the page that can
//! take it, preferring what just appeared (a menu item after a hover) and
//! never anything the risk gate calls irreversible or off the seed's site.

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::domain::{Action, Element, ElementId, Observation};
use crate::planner::gate::{GateRules, risks};

/// The four interactions a walk performs; the training data knows no others.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interaction {
    Click,
    Hover,
    Type,
    Select,
}

impl Interaction {
    pub const ALL: [Interaction; 4] = [
        Interaction::Click,
        Interaction::Hover,
        Interaction::Type,
        Interaction::Select,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Interaction::Click => "click",
            Interaction::Hover => "hover",
            Interaction::Type => "type",
            Interaction::Select => "select",
        }
    }

    /// The training data's action type: `CLICK`, `HOVER`, `TYPE`, `SELECT`.
    pub fn upper(self) -> &'static str {
        match self {
            Interaction::Click => "CLICK",
            Interaction::Hover => "HOVER",
            Interaction::Type => "TYPE",
            Interaction::Select => "SELECT",
        }
    }
}

impl fmt::Display for Interaction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How often each interaction is drawn, as weights (normalised when drawn).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActionMix {
    pub click: f64,
    pub hover: f64,
    #[serde(rename = "type")]
    pub type_: f64,
    pub select: f64,
}

impl Default for ActionMix {
    /// Draw weights that make the KEPT instances about as click-heavy as the
    /// paper's data (84 % click, 7.6 % hover, 6.9 % type, 1.5 % select),
    /// measured on the sandbox with a describer that sees pixels. The draw
    /// is not the outcome: a hover is kept only when it changed something
    /// (about half the time; offline, where only the element list counts,
    /// almost never), while typing is nearly always kept and a page
    /// without a select hands its share to the other interactions.
    fn default() -> ActionMix {
        ActionMix {
            click: 0.76,
            hover: 0.08,
            type_: 0.10,
            select: 0.06,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MixError {
    #[error(
        "`{0}` in --mix is not KIND=WEIGHT; write for example click=0.6,hover=0.2,type=0.15,select=0.05"
    )]
    Syntax(String),
    #[error(
        "`{0}` in --mix is not an interaction; the interactions are click, hover, type, select"
    )]
    Kind(String),
    #[error("the weight of {kind} in --mix must be a number of at least 0, not `{value}`")]
    Weight { kind: String, value: String },
    #[error("every weight in --mix is 0: nothing could ever be drawn")]
    AllZero,
}

impl FromStr for ActionMix {
    type Err = MixError;

    /// `click=0.6,hover=0.2,type=0.15,select=0.05`; a kind left out weighs 0.
    fn from_str(text: &str) -> Result<ActionMix, MixError> {
        let mut mix = ActionMix {
            click: 0.0,
            hover: 0.0,
            type_: 0.0,
            select: 0.0,
        };
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (kind, value) = part
                .split_once('=')
                .ok_or_else(|| MixError::Syntax(part.to_string()))?;
            let (kind, value) = (kind.trim(), value.trim());
            let weight: f64 = value
                .parse()
                .ok()
                .filter(|w: &f64| w.is_finite() && *w >= 0.0)
                .ok_or_else(|| MixError::Weight {
                    kind: kind.to_string(),
                    value: value.to_string(),
                })?;
            let slot = match kind.to_ascii_lowercase().as_str() {
                "click" => &mut mix.click,
                "hover" => &mut mix.hover,
                "type" => &mut mix.type_,
                "select" => &mut mix.select,
                _ => return Err(MixError::Kind(kind.to_string())),
            };
            *slot = weight;
        }
        if Interaction::ALL.iter().all(|i| mix.weight(*i) == 0.0) {
            return Err(MixError::AllZero);
        }
        Ok(mix)
    }
}

impl ActionMix {
    pub fn weight(&self, interaction: Interaction) -> f64 {
        match interaction {
            Interaction::Click => self.click,
            Interaction::Hover => self.hover,
            Interaction::Type => self.type_,
            Interaction::Select => self.select,
        }
    }
}

/// Elements are recognised across observations by role and name (ids are
/// per observation), as the observed difference matches them.
pub type ElementKey = (String, String);

pub fn key(e: &Element) -> ElementKey {
    (e.role.clone(), e.name.clone())
}

/// The interactive elements of `after` that `before` did not have.
pub fn appeared(before: &Observation, after: &Observation) -> HashSet<ElementKey> {
    let old: HashSet<ElementKey> = before.elements.iter().map(key).collect();
    after
        .elements
        .iter()
        .filter(|e| e.is_interactive())
        .map(key)
        .filter(|k| !old.contains(k))
        .collect()
}

/// What the walk remembers between steps to shape its next choice.
#[derive(Debug, Clone, Default)]
pub struct WalkMemory {
    /// Elements that appeared with the last interaction.
    pub fresh: HashSet<ElementKey>,
    /// How often each element was acted on in this walk.
    pub visited: HashMap<ElementKey, u32>,
    /// Texts typed in this walk: typing one again mostly changes nothing.
    pub typed: HashSet<String>,
}

impl WalkMemory {
    pub fn remember(&mut self, acted_on: &Element, before: &Observation, after: &Observation) {
        *self.visited.entry(key(acted_on)).or_default() += 1;
        self.fresh = appeared(before, after);
    }

    /// Whether typing `text` into `field` would repeat what the walk did.
    pub fn repeats(&self, field: &Element, text: &str) -> bool {
        self.typed.contains(text) || field.value.as_deref() == Some(text)
    }
}

/// The next interaction: what, on which element, and for a select the
/// option. Typed text comes later, from the query writer.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    pub interaction: Interaction,
    pub id: ElementId,
    /// For a select: the option to choose (never the one already chosen).
    pub option: Option<String>,
    /// For typing: whether Enter follows. Only search fields get it: Enter in
    /// any other form would submit it, and a submitted form may be
    /// irreversible.
    pub enter: bool,
}

impl Choice {
    /// The action, given the text to type (ignored by other interactions).
    pub fn action(&self, text: &str) -> Action {
        match self.interaction {
            Interaction::Click => Action::Click { id: self.id },
            Interaction::Hover => Action::Hover { id: self.id },
            Interaction::Type => Action::Type {
                id: self.id,
                text: text.to_string(),
                enter: self.enter,
            },
            Interaction::Select => Action::Select {
                id: self.id,
                option: self.option.clone().unwrap_or_default(),
            },
        }
    }
}

/// A field one types into, of whatever kind (passwords included).
fn is_field(e: &Element) -> bool {
    matches!(e.role.as_str(), "textbox" | "searchbox")
        || (e.role == "combobox" && e.options.is_empty())
}

/// A field a walk may type into: never a password, never a file picker.
fn is_text_field(e: &Element) -> bool {
    let kind = e.input_type.as_deref().unwrap_or("text");
    is_field(e) && !matches!(kind, "password" | "hidden" | "file" | "checkbox" | "radio")
}

fn is_select(e: &Element) -> bool {
    e.options.len() >= 2
}

/// A field whose Enter runs a search rather than submitting a form.
pub fn is_search_field(e: &Element) -> bool {
    let name = e.name.to_lowercase();
    e.role == "searchbox"
        || e.input_type.as_deref() == Some("search")
        || ["search", "query", "find", "keyword"]
            .iter()
            .any(|w| name.contains(w))
}

/// Whether `interaction` may be performed on `e` at all.
fn fits(interaction: Interaction, e: &Element) -> bool {
    if e.disabled || e.id.is_none() {
        return false;
    }
    match interaction {
        Interaction::Type => is_text_field(e),
        Interaction::Select => is_select(e),
        // Clicking a field only focuses it; hovering one shows nothing.
        Interaction::Hover => !is_field(e) && !is_select(e) && e.role != "StaticText",
        // A button of a POST form submits what the server keeps (a comment,
        // an order, a sign-out); whether that can be undone is unknowable,
        // so walks never press one, whatever its name says.
        Interaction::Click => {
            let submits_a_post = e.role == "button" && e.in_post_form();
            !(is_field(e) || is_select(e) || e.role == "StaticText" || submits_a_post)
        }
    }
}

/// How a walk weighs elements: fresh ones up, visited ones down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preferences {
    pub fresh: f64,
    pub visited: f64,
}

impl Default for Preferences {
    fn default() -> Preferences {
        Preferences {
            fresh: 4.0,
            visited: 0.25,
        }
    }
}

/// Draws the next interaction, or `None` when the page offers none that
/// is safe. `gate` holds the seed's site as the only allowed domain.
pub fn choose(
    obs: &Observation,
    memory: &WalkMemory,
    mix: &ActionMix,
    prefs: Preferences,
    gate: &GateRules,
    rng: &mut fastrand::Rng,
) -> Option<Choice> {
    let safe = |interaction: Interaction, e: &Element| {
        let Some(id) = e.id else { return false };
        fits(interaction, e) && {
            // The gate judges the action itself; the text typed does not
            // change its verdict (password fields are never text fields here).
            let probe = Choice {
                interaction,
                id,
                option: e.options.first().cloned(),
                enter: false,
            };
            risks(&probe.action(""), obs, gate).is_empty()
        }
    };
    let pools: Vec<(Interaction, Vec<&Element>)> = Interaction::ALL
        .iter()
        .filter(|i| mix.weight(**i) > 0.0)
        .map(|i| (*i, obs.elements.iter().filter(|e| safe(*i, e)).collect()))
        .filter(|(_, pool): &(Interaction, Vec<&Element>)| !pool.is_empty())
        .collect();
    let weights: Vec<f64> = pools.iter().map(|(i, _)| mix.weight(*i)).collect();
    let (interaction, pool) = &pools[draw(&weights, rng)?];
    let weights: Vec<f64> = pool
        .iter()
        .map(|e| {
            let k = key(e);
            let mut w = 1.0;
            if memory.fresh.contains(&k) {
                w *= prefs.fresh;
            }
            if let Some(n) = memory.visited.get(&k) {
                w *= prefs.visited.powi(*n as i32);
            }
            w
        })
        .collect();
    let element = pool[draw(&weights, rng)?];
    // `safe` admitted only elements with ids.
    let id = element.id?;
    let option = match interaction {
        Interaction::Select => {
            let current = element.value.as_deref().unwrap_or("");
            let others: Vec<&String> = element.options.iter().filter(|o| *o != current).collect();
            Some(others.get(rng.usize(..others.len().max(1)))?.to_string())
        }
        _ => None,
    };
    Some(Choice {
        interaction: *interaction,
        id,
        option,
        enter: *interaction == Interaction::Type
            && is_search_field(element)
            && !element.in_post_form(),
    })
}

/// An index drawn with probability proportional to its weight; `None`
/// when every weight is zero.
fn draw(weights: &[f64], rng: &mut fastrand::Rng) -> Option<usize> {
    let total: f64 = weights.iter().filter(|w| **w > 0.0).sum();
    if total <= 0.0 {
        return None;
    }
    let mut at = rng.f64() * total;
    for (i, w) in weights.iter().enumerate() {
        if *w <= 0.0 {
            continue;
        }
        if at < *w {
            return Some(i);
        }
        at -= w;
    }
    // Rounding can leave `at` a hair above the last weight.
    weights.iter().rposition(|w| *w > 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::gate::Autonomy;

    fn el(id: u32, role: &str, name: &str) -> Element {
        Element::control(id, role, name)
    }

    fn page(elements: Vec<Element>) -> Observation {
        Observation {
            url: "http://127.0.0.1:9/".into(),
            elements,
            ..Observation::default()
        }
    }

    fn gate() -> GateRules {
        GateRules::for_start(Autonomy::Auto, "http://127.0.0.1:9/", &[])
    }

    fn draws(obs: &Observation, memory: &WalkMemory, mix: &ActionMix, n: usize) -> Vec<Choice> {
        let mut rng = fastrand::Rng::with_seed(7);
        (0..n)
            .filter_map(|_| choose(obs, memory, mix, Preferences::default(), &gate(), &mut rng))
            .collect()
    }

    #[test]
    fn mix_parses_weights_and_names_what_is_wrong() {
        let mix: ActionMix = "click=1, type=0.5".parse().unwrap();
        assert_eq!(
            (mix.click, mix.hover, mix.type_, mix.select),
            (1.0, 0.0, 0.5, 0.0)
        );
        assert_eq!(
            "click".parse::<ActionMix>(),
            Err(MixError::Syntax("click".into()))
        );
        assert_eq!(
            "scroll=1".parse::<ActionMix>(),
            Err(MixError::Kind("scroll".into()))
        );
        assert!(matches!(
            "click=-1".parse::<ActionMix>(),
            Err(MixError::Weight { .. })
        ));
        assert!(matches!(
            "click=NaN".parse::<ActionMix>(),
            Err(MixError::Weight { .. })
        ));
        assert_eq!(
            "click=0,hover=0".parse::<ActionMix>(),
            Err(MixError::AllZero)
        );
        assert!(MixError::AllZero.to_string().contains("--mix"));
    }

    #[test]
    fn irreversible_and_off_site_controls_are_never_chosen() {
        let mut offsite = el(2, "link", "Partner store");
        offsite.href = Some("https://elsewhere.example/".into());
        let mut password = el(4, "textbox", "Password");
        password.input_type = Some("password".into());
        let obs = page(vec![
            el(0, "button", "Place order"),
            el(1, "button", "Delete listing"),
            offsite,
            el(3, "link", "Laptops"),
            password,
        ]);
        let mix: ActionMix = "click=1,type=1".parse().unwrap();
        let chosen = draws(&obs, &WalkMemory::default(), &mix, 200);
        assert_eq!(chosen.len(), 200);
        assert!(chosen.iter().all(|c| c.id == ElementId(3)), "{chosen:?}");
    }

    #[test]
    fn buttons_of_post_forms_are_never_pressed_and_their_fields_never_get_enter() {
        let post = |mut e: Element| {
            e.form_method = Some("post".into());
            e
        };
        let obs = page(vec![
            post(el(0, "button", "Comment")),
            post(el(1, "button", "Sign out")),
            post(el(2, "searchbox", "Search in this thread")),
            post(el(3, "checkbox", "Notify me")),
            el(4, "button", "Search"),
        ]);
        let mix: ActionMix = "click=1,type=1".parse().unwrap();
        for c in draws(&obs, &WalkMemory::default(), &mix, 300) {
            match c.interaction {
                Interaction::Click => {
                    assert!(c.id == ElementId(3) || c.id == ElementId(4), "{c:?}")
                }
                Interaction::Type => assert!(!c.enter, "Enter would submit the POST form"),
                _ => unreachable!(),
            }
        }
    }

    #[test]
    fn each_interaction_goes_to_elements_that_take_it() {
        let mut select = el(2, "combobox", "Colour");
        select.options = vec!["Red".into(), "Blue".into()];
        select.value = Some("Red".into());
        let obs = page(vec![
            el(0, "link", "Home"),
            el(1, "textbox", "Your name"),
            select,
            el(3, "searchbox", "Search products"),
        ]);
        let chosen = draws(&obs, &WalkMemory::default(), &ActionMix::default(), 400);
        for c in &chosen {
            match c.interaction {
                Interaction::Click | Interaction::Hover => assert_eq!(c.id, ElementId(0)),
                Interaction::Type => {
                    assert!(c.id == ElementId(1) || c.id == ElementId(3));
                    // Enter only where it searches.
                    assert_eq!(c.enter, c.id == ElementId(3));
                }
                Interaction::Select => {
                    assert_eq!(c.id, ElementId(2));
                    assert_eq!(
                        c.option.as_deref(),
                        Some("Blue"),
                        "never the current option"
                    );
                }
            }
        }
        let clicks = chosen
            .iter()
            .filter(|c| c.interaction == Interaction::Click)
            .count();
        let selects = chosen
            .iter()
            .filter(|c| c.interaction == Interaction::Select)
            .count();
        assert!(clicks > 3 * selects, "clicks {clicks}, selects {selects}");
    }

    #[test]
    fn just_appeared_elements_are_preferred_and_visited_ones_avoided() {
        let before = page(vec![el(0, "button", "Categories"), el(3, "link", "Help")]);
        let after = page(vec![
            el(0, "button", "Categories"),
            el(1, "menuitem", "Laptops"),
            el(2, "menuitem", "Phones"),
            el(3, "link", "Help"),
        ]);
        let mut memory = WalkMemory::default();
        memory.remember(&before.elements[0], &before, &after);
        let fresh: HashSet<_> = ["Laptops", "Phones"]
            .iter()
            .map(|n| ("menuitem".to_string(), n.to_string()))
            .collect();
        assert_eq!(memory.fresh, fresh);
        let mix: ActionMix = "click=1".parse().unwrap();
        let chosen = draws(&after, &memory, &mix, 900);
        let count = |id: u32| chosen.iter().filter(|c| c.id == ElementId(id)).count();
        // Weights 0.25, 4, 4, 1 out of 9.25.
        assert!(count(1) > 3 * count(3), "{} vs {}", count(1), count(3));
        assert!(count(3) > 2 * count(0), "{} vs {}", count(3), count(0));
    }

    #[test]
    fn a_page_without_safe_controls_offers_nothing() {
        let obs = page(vec![
            el(0, "button", "Confirm purchase"),
            Element {
                role: "StaticText".into(),
                name: "Thanks".into(),
                ..Element::default()
            },
        ]);
        let mix: ActionMix = "click=1,type=1,select=1".parse().unwrap();
        assert!(draws(&obs, &WalkMemory::default(), &mix, 20).is_empty());
        // Hovering commits nothing, so it stays possible.
        let hover: ActionMix = "hover=1".parse().unwrap();
        assert_eq!(draws(&obs, &WalkMemory::default(), &hover, 5).len(), 5);
    }

    #[test]
    fn a_text_typed_before_or_already_held_is_a_repeat() {
        let mut memory = WalkMemory::default();
        let mut field = el(1, "searchbox", "Search");
        assert!(!memory.repeats(&field, "tent"));
        memory.typed.insert("tent".into());
        assert!(memory.repeats(&field, "tent"));
        field.value = Some("boots".into());
        assert!(memory.repeats(&field, "boots"));
        assert!(!memory.repeats(&field, "stove"));
    }

    #[test]
    fn draw_respects_zero_weights() {
        let mut rng = fastrand::Rng::with_seed(1);
        for _ in 0..100 {
            assert_eq!(draw(&[0.0, 2.0, 0.0], &mut rng), Some(1));
        }
        assert_eq!(draw(&[0.0, 0.0], &mut rng), None);
        assert_eq!(draw(&[], &mut rng), None);
    }
}
