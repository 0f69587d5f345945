//! What the agent sees of a page, and its text form for prompts.

use std::fmt::{self, Write as _};

use serde::{Deserialize, Serialize};

use super::action::ElementId;
use super::dialog::Dialog;

/// A box in CSS pixels, relative to the viewport.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Rect {
    pub x: f64,
    pub y: f64,
    pub width: f64,
    pub height: f64,
}

impl Rect {
    pub fn center(&self) -> (f64, f64) {
        (self.x + self.width / 2.0, self.y + self.height / 2.0)
    }
}

/// One line of the element list: an interactive element (with an id) or
/// visible static text (without one).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Element {
    /// `None` for static text, which cannot be acted on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<ElementId>,
    /// The ARIA role (explicit or implied by the tag); `StaticText` for text.
    pub role: String,
    /// The accessible name (or the text itself for static text).
    pub name: String,
    /// The current value of a text field or the selected option of a select.
    /// Password fields never expose their value: it is masked here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<String>,
    /// For checkboxes, radios, switches and toggle buttons.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checked: Option<bool>,
    /// The options of a select, in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub options: Vec<String>,
    /// The chosen options of a multiple select, in page order (its `value`
    /// stays unset: option labels may hold the commas a joined value would use).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub selected: Vec<String>,
    /// Whether a tree item (or a treegrid row) is open; `None` for leaves
    /// and for everything else.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expanded: Option<bool>,
    /// A `<textarea>`: Enter adds a line there instead of submitting.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub multiline: bool,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub disabled: bool,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub focused: bool,
    /// The input type (`text`, `password`, `email`, ...), for inputs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_type: Option<String>,
    /// The link target, for links (the risk gate and the offline policy read it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub href: Option<String>,
    /// For controls in a form: how it submits (`get`, `post`, `dialog`),
    /// a button's `formmethod` first. Not in the text form.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub form_method: Option<String>,
    pub bbox: Rect,
}

impl Element {
    /// An interactive element with only an id, a role and a name: what unit
    /// tests build their pages from.
    #[cfg(test)]
    pub fn control(id: u32, role: &str, name: &str) -> Element {
        Element {
            id: Some(ElementId(id)),
            role: role.into(),
            name: name.into(),
            ..Element::default()
        }
    }

    pub fn is_interactive(&self) -> bool {
        self.id.is_some()
    }

    pub fn is_password(&self) -> bool {
        self.input_type.as_deref() == Some("password")
    }

    /// Whether the control belongs to a form that submits by POST.
    pub fn in_post_form(&self) -> bool {
        self.form_method.as_deref() == Some("post")
    }
}

impl fmt::Display for Element {
    /// `[12] [button] [Add to Cart]`, `[] [StaticText] [...]`, then the state:
    /// `type: email` or `multiline`, `value: "..."`, `checked: true`,
    /// `expanded: false`, `options: "S" | "M"`, `selected: "S"`, `disabled`,
    /// `focused`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.id {
            Some(id) => write!(f, "[{id}] ")?,
            None => f.write_str("[] ")?,
        }
        write!(f, "[{}] [{}]", self.role, one_line(&self.name))?;
        // The kind of field matters to a policy (a password, a date, a text
        // field against a contenteditable); checkboxes, radios and buttons
        // are already named by their role.
        if let Some(kind) = self
            .input_type
            .as_deref()
            .filter(|t| !matches!(*t, "checkbox" | "radio" | "submit" | "button" | ""))
        {
            write!(f, " type: {kind}")?;
        }
        if self.multiline {
            f.write_str(" multiline")?;
        }
        if let Some(value) = &self.value {
            write!(f, " value: {:?}", one_line(value))?;
        }
        if let Some(checked) = self.checked {
            write!(f, " checked: {checked}")?;
        }
        if let Some(expanded) = self.expanded {
            write!(f, " expanded: {expanded}")?;
        }
        for (label, list) in [
            (" options: ", &self.options),
            (" selected: ", &self.selected),
        ] {
            if list.is_empty() {
                continue;
            }
            f.write_str(label)?;
            for (i, option) in list.iter().enumerate() {
                if i > 0 {
                    f.write_str(" | ")?;
                }
                write!(f, "{:?}", one_line(option))?;
            }
        }
        if self.disabled {
            f.write_str(" disabled")?;
        }
        if self.focused {
            f.write_str(" focused")?;
        }
        Ok(())
    }
}

/// Element names come from page text; one element is one line.
fn one_line(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for word in text.split_whitespace() {
        if !out.is_empty() {
            out.push(' ');
        }
        out.push_str(word);
    }
    out
}

#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Tab {
    pub index: usize,
    pub url: String,
    pub title: String,
    pub active: bool,
}

/// Where the viewport is in the page, in CSS pixels.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Scroll {
    pub x: f64,
    pub y: f64,
    pub viewport_width: f64,
    pub viewport_height: f64,
    pub page_width: f64,
    pub page_height: f64,
}

impl Scroll {
    /// The share of the page above the viewport's bottom edge, 0..=100.
    pub fn percent_seen(&self) -> u32 {
        if self.page_height <= 0.0 {
            return 100;
        }
        let seen = (self.y + self.viewport_height) / self.page_height * 100.0;
        seen.clamp(0.0, 100.0).round() as u32
    }
}

/// A PNG image of the viewport.
#[derive(Clone, PartialEq, Eq, Default)]
pub struct Screenshot {
    pub png: Vec<u8>,
}

impl fmt::Debug for Screenshot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Screenshot({} bytes)", self.png.len())
    }
}

/// One observation of the browser: everything a policy sees at one step.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Observation {
    pub url: String,
    pub title: String,
    /// The HTTP status of the main document's response, when known (not
    /// for files or about:blank). A 404 or 500 page can look like any
    /// other; this says it is an error. Absent in sessions recorded before
    /// it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub status: Option<u16>,
    pub tabs: Vec<Tab>,
    pub scroll: Scroll,
    pub elements: Vec<Element>,
    /// Kept out of JSON: sessions store screenshots as files beside the journal.
    #[serde(skip)]
    pub screenshot: Option<Screenshot>,
    /// The screenshot with Set-of-Mark boxes labelled by element id, when asked for.
    #[serde(skip)]
    pub som_screenshot: Option<Screenshot>,
    /// A JavaScript dialog open in the active tab. While it is open the page
    /// cannot be read (no elements) and only answering it acts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dialog: Option<Dialog>,
    /// Dialogs answered without asking anyone (alerts) since the last
    /// observation, so what they said is not lost.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dialog_notes: Vec<Dialog>,
}

impl Observation {
    pub fn element(&self, id: ElementId) -> Option<&Element> {
        self.elements.iter().find(|e| e.id == Some(id))
    }

    /// The ids an action may name, in order.
    pub fn ids(&self) -> impl Iterator<Item = ElementId> + '_ {
        self.elements.iter().filter_map(|e| e.id)
    }

    /// The header lines of the text form: url, title, the status when it is
    /// not a success, tabs, scroll position.
    pub fn header(&self) -> String {
        let mut out = String::new();
        // Writing to a String cannot fail.
        let _ = writeln!(out, "URL: {}", self.url);
        let _ = writeln!(out, "Title: {}", one_line(&self.title));
        // Only an unusual status is worth a line: every page the agent sees
        // would otherwise carry "Status: 200", in every prompt.
        if let Some(status) = self.status.filter(|s| !(200..300).contains(s)) {
            let _ = writeln!(out, "Status: {status}");
        }
        out.push_str("Tabs:");
        for tab in &self.tabs {
            let _ = write!(
                out,
                " [{}] {}{}",
                tab.index,
                one_line(&tab.title),
                if tab.active { " (current)" } else { "" }
            );
            if tab.index + 1 < self.tabs.len() {
                out.push(';');
            }
        }
        out.push('\n');
        let _ = writeln!(
            out,
            "Scroll: {:.0} of {:.0} px ({}% of the page seen)",
            self.scroll.y,
            self.scroll.page_height,
            self.scroll.percent_seen()
        );
        for note in &self.dialog_notes {
            let _ = writeln!(out, "{}", note.note());
        }
        if let Some(dialog) = &self.dialog {
            let _ = writeln!(out, "{}", dialog.line());
        }
        out
    }
}

impl fmt::Display for Observation {
    /// The text form prompts show: the header, then one line per element.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.header())?;
        for element in &self.elements {
            writeln!(f, "{element}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn button(id: u32, name: &str) -> Element {
        Element {
            id: Some(ElementId(id)),
            role: "button".into(),
            name: name.into(),
            ..Element::default()
        }
    }

    #[test]
    fn element_lines_follow_the_design() {
        assert_eq!(
            button(12, "Add to Cart").to_string(),
            "[12] [button] [Add to Cart]"
        );
        let text = Element {
            role: "StaticText".into(),
            name: "Free shipping\n over $50".into(),
            ..Element::default()
        };
        assert_eq!(text.to_string(), "[] [StaticText] [Free shipping over $50]");
    }

    #[test]
    fn element_lines_show_value_checked_options_and_flags() {
        let input = Element {
            id: Some(ElementId(3)),
            role: "textbox".into(),
            name: "Search".into(),
            value: Some("red shoes".into()),
            focused: true,
            ..Element::default()
        };
        assert_eq!(
            input.to_string(),
            "[3] [textbox] [Search] value: \"red shoes\" focused"
        );
        let select = Element {
            id: Some(ElementId(4)),
            role: "combobox".into(),
            name: "Size".into(),
            value: Some("M".into()),
            options: vec!["S".into(), "M".into()],
            ..Element::default()
        };
        assert_eq!(
            select.to_string(),
            "[4] [combobox] [Size] value: \"M\" options: \"S\" | \"M\""
        );
        let check = Element {
            id: Some(ElementId(5)),
            role: "checkbox".into(),
            name: "Gift wrap".into(),
            checked: Some(false),
            disabled: true,
            ..Element::default()
        };
        assert_eq!(
            check.to_string(),
            "[5] [checkbox] [Gift wrap] checked: false disabled"
        );
    }

    #[test]
    fn element_lines_tell_fields_tree_items_and_multiple_selects_apart() {
        let field = |kind: Option<&str>, multiline| Element {
            id: Some(ElementId(1)),
            role: "textbox".into(),
            name: "Note".into(),
            input_type: kind.map(Into::into),
            multiline,
            ..Element::default()
        };
        assert_eq!(
            field(Some("text"), false).to_string(),
            "[1] [textbox] [Note] type: text"
        );
        assert_eq!(
            field(Some("email"), false).to_string(),
            "[1] [textbox] [Note] type: email"
        );
        assert_eq!(
            field(None, true).to_string(),
            "[1] [textbox] [Note] multiline"
        );
        assert_eq!(
            field(None, false).to_string(),
            "[1] [textbox] [Note]",
            "a contenteditable"
        );
        let item = Element {
            id: Some(ElementId(2)),
            role: "treeitem".into(),
            name: "Inbox".into(),
            expanded: Some(false),
            ..Element::default()
        };
        assert_eq!(item.to_string(), "[2] [treeitem] [Inbox] expanded: false");
        let toppings = Element {
            id: Some(ElementId(3)),
            role: "listbox".into(),
            name: "Toppings".into(),
            options: vec!["Cheese".into(), "Olives, green".into()],
            selected: vec!["Olives, green".into()],
            ..Element::default()
        };
        assert_eq!(
            toppings.to_string(),
            "[3] [listbox] [Toppings] options: \"Cheese\" | \"Olives, green\" selected: \"Olives, green\""
        );
        // Absent in JSON when unset, so older observations read the same.
        let json = serde_json::to_value(&item).unwrap();
        assert_eq!(json["expanded"], false);
        assert!(json.get("selected").is_none() && json.get("multiline").is_none());
    }

    #[test]
    fn text_form_starts_with_url_title_and_tabs() {
        let obs = Observation {
            url: "http://127.0.0.1:1/".into(),
            title: "Shop".into(),
            tabs: vec![
                Tab {
                    index: 0,
                    url: "http://127.0.0.1:1/".into(),
                    title: "Shop".into(),
                    active: true,
                },
                Tab {
                    index: 1,
                    url: "about:blank".into(),
                    title: "".into(),
                    active: false,
                },
            ],
            scroll: Scroll {
                y: 0.0,
                viewport_height: 720.0,
                page_height: 1440.0,
                ..Scroll::default()
            },
            elements: vec![button(0, "Go")],
            ..Observation::default()
        };
        let text = obs.to_string();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "URL: http://127.0.0.1:1/");
        assert_eq!(lines[1], "Title: Shop");
        assert_eq!(lines[2], "Tabs: [0] Shop (current); [1] ");
        assert_eq!(lines[3], "Scroll: 0 of 1440 px (50% of the page seen)");
        assert_eq!(lines[4], "[0] [button] [Go]");
    }

    #[test]
    fn element_lookup_by_id() {
        let obs = Observation {
            elements: vec![button(0, "A"), button(1, "B")],
            ..Observation::default()
        };
        assert_eq!(
            obs.element(ElementId(1)).map(|e| e.name.as_str()),
            Some("B")
        );
        assert!(obs.element(ElementId(9)).is_none());
        assert_eq!(obs.ids().count(), 2);
    }

    #[test]
    fn an_error_status_gets_a_header_line_and_a_success_none() {
        let page = |status| Observation {
            url: "http://127.0.0.1:1/nowhere".into(),
            title: "Page not found".into(),
            status,
            ..Observation::default()
        };
        let lines = |obs: &Observation| -> Vec<String> {
            obs.header().lines().map(str::to_string).collect()
        };
        assert_eq!(lines(&page(Some(404)))[2], "Status: 404");
        assert_eq!(lines(&page(Some(503)))[2], "Status: 503");
        for quiet in [Some(200), Some(204), None] {
            assert!(
                !page(quiet).header().contains("Status:"),
                "{quiet:?}: {}",
                page(quiet).header()
            );
        }
    }

    #[test]
    fn the_status_is_in_json_when_known_and_old_observations_still_read() {
        let json = serde_json::to_value(Observation {
            status: Some(200),
            ..Observation::default()
        })
        .unwrap();
        assert_eq!(json["status"], 200);
        let unknown = serde_json::to_value(Observation::default()).unwrap();
        assert!(unknown.get("status").is_none());
        // As journaled before the field existed.
        let old = r#"{"url":"http://a/","title":"A","tabs":[],"scroll":{"x":0,"y":0,"viewport_width":1,"viewport_height":1,"page_width":1,"page_height":1},"elements":[]}"#;
        let read: Observation = serde_json::from_str(old).unwrap();
        assert_eq!(read.status, None);
        assert_eq!(read.url, "http://a/");
    }
}
