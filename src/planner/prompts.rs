//! Prompt templates (our own words, meeting the contracts of DESIGN §1) and
//! how requests are laid out.
//!
//! Every request of a step, whatever its role, begins with the same shared
//! context (objective, page and history, then the screenshot), continues with
//! the role's instructions (the `*_system` templates) and ends with what is
//! specific to one candidate or trajectory. Providers that cache prompt
//! prefixes (OpenAI, vLLM) then serve most of a step's input from cache, the
//! first request of each role included. The instructions are not a system
//! message because a system message comes first, and would end the prefix
//! the roles share at its first character.

use std::collections::BTreeMap;

use crate::domain::{Action, ImaginedStep, Observation};
use crate::llm::{ImageDetail, Message, Part, Png};

use super::roles::StepContext;

/// The template names, which are also the file names (`NAME.txt`) a prompt
/// directory may override.
pub const NAMES: [&str; 16] = [
    "policy_system",
    "context",
    "page_text_only",
    "page_som",
    "imagined",
    "refiner_system",
    "refiner_user",
    "world_model_system",
    "world_model_user",
    "world_model_dreamer",
    "reward_system",
    "reward_user",
    "value_user",
    "describer_system",
    "describer_user",
    "explore_query",
];

/// The built-in text of template `name` (empty for an unknown name).
pub fn builtin(name: &str) -> &'static str {
    match name {
        "policy_system" => include_str!("prompts/policy_system.txt"),
        "context" => include_str!("prompts/context.txt"),
        "page_text_only" => include_str!("prompts/page_text_only.txt"),
        "page_som" => include_str!("prompts/page_som.txt"),
        "imagined" => include_str!("prompts/imagined.txt"),
        "refiner_system" => include_str!("prompts/refiner_system.txt"),
        "refiner_user" => include_str!("prompts/refiner_user.txt"),
        "world_model_system" => include_str!("prompts/world_model_system.txt"),
        "world_model_user" => include_str!("prompts/world_model_user.txt"),
        "world_model_dreamer" => include_str!("prompts/world_model_dreamer.txt"),
        "reward_system" => include_str!("prompts/reward_system.txt"),
        "reward_user" => include_str!("prompts/reward_user.txt"),
        "value_user" => include_str!("prompts/value_user.txt"),
        "describer_system" => include_str!("prompts/describer_system.txt"),
        "describer_user" => include_str!("prompts/describer_user.txt"),
        "explore_query" => include_str!("prompts/explore_query.txt"),
        _ => "",
    }
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum PromptError {
    #[error("there is no prompt template named `{0}`; the names are {names}", names = NAMES.join(", "))]
    UnknownName(String),
    #[error(
        "prompt template `{name}` uses `{{{{{placeholder}}}}}`, which it does not get; it gets {allowed}"
    )]
    UnknownPlaceholder {
        name: String,
        placeholder: String,
        allowed: String,
    },
}

/// The placeholders each template is filled with.
pub fn placeholders(name: &str) -> &'static [&'static str] {
    match name {
        "context" => &["task", "observation", "history"],
        "imagined" => &["chain"],
        "refiner_user" => &["candidates"],
        "world_model_user" => &["chain", "action", "target"],
        "world_model_dreamer" => &["description"],
        "reward_user" => &["trajectory"],
        "describer_user" => &["action", "element", "url_before", "url_after", "difference"],
        "explore_query" => &["url", "title", "field"],
        _ => &[],
    }
}

/// Which picture of the page a role gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sight {
    /// The plain screenshot, when the step has one.
    #[default]
    Screenshot,
    /// The screenshot with every interactive element boxed and labelled with
    /// its id, and a note saying so; the plain one when the step has none.
    SetOfMark,
    /// No picture (text-only models), and a note saying the page is text.
    TextOnly,
}

/// How a role looks at the page: which picture, and how closely.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Look {
    pub sight: Sight,
    pub detail: ImageDetail,
}

impl From<ImageDetail> for Look {
    fn from(detail: ImageDetail) -> Look {
        Look {
            sight: Sight::Screenshot,
            detail,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct Prompts {
    overrides: BTreeMap<String, String>,
}

impl Prompts {
    /// Built-in templates with some replaced (name → text), each checked for
    /// placeholders it would not be given.
    pub fn with_overrides(overrides: BTreeMap<String, String>) -> Result<Prompts, PromptError> {
        for (name, text) in &overrides {
            if !NAMES.contains(&name.as_str()) {
                return Err(PromptError::UnknownName(name.clone()));
            }
            let allowed = placeholders(name);
            let mut rest = text.as_str();
            while let Some(start) = rest.find("{{") {
                let after = &rest[start + 2..];
                let Some(end) = after.find("}}") else { break };
                let key = after[..end].trim();
                if !allowed.contains(&key) {
                    return Err(PromptError::UnknownPlaceholder {
                        name: name.clone(),
                        placeholder: key.to_string(),
                        allowed: if allowed.is_empty() {
                            "none".into()
                        } else {
                            allowed
                                .iter()
                                .map(|a| format!("{{{{{a}}}}}"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        },
                    });
                }
                rest = &after[end + 2..];
            }
        }
        Ok(Prompts { overrides })
    }

    fn template(&self, name: &str) -> &str {
        self.overrides
            .get(name)
            .map(String::as_str)
            .unwrap_or_else(|| builtin(name))
    }

    fn fill(&self, name: &str, values: &[(&str, &str)]) -> String {
        let mut out = self.template(name).to_string();
        for (key, value) in values {
            out = out.replace(&format!("{{{{{key}}}}}"), value);
        }
        out
    }

    /// The shared context: objective, page, history.
    pub fn context(&self, ctx: &StepContext) -> String {
        let history = if ctx.history.is_empty() {
            "None".to_string()
        } else {
            ctx.history
                .iter()
                .enumerate()
                .map(|(i, a)| format!("{}. {a}", i + 1))
                .collect::<Vec<_>>()
                .join("\n")
        };
        self.fill(
            "context",
            &[
                ("task", &ctx.task),
                ("observation", &ctx.observation.to_string()),
                ("history", &history),
            ],
        )
    }

    /// Shared context text and picture (the prefix every role that looks the
    /// same way shares), then the role's instructions; the caller appends its
    /// own tail.
    fn prefix(&self, instructions: &str, ctx: &StepContext, look: Look) -> Vec<Part> {
        let mut parts = vec![Part::Text(self.context(ctx))];
        parts.extend(self.picture(ctx, look));
        parts.push(Part::Text(self.template(instructions).to_string()));
        parts
    }

    /// The page's picture as `look` asks for it, with the note that explains
    /// a marked picture or the lack of one.
    fn picture(&self, ctx: &StepContext, look: Look) -> Vec<Part> {
        let plain = || {
            ctx.screenshot
                .iter()
                .map(|png| image(png, look.detail))
                .collect()
        };
        match look.sight {
            Sight::Screenshot => plain(),
            Sight::TextOnly => vec![Part::Text(self.template("page_text_only").to_string())],
            Sight::SetOfMark => match &ctx.observation.som_screenshot {
                Some(shot) if !shot.png.is_empty() => vec![
                    image(&Png(std::sync::Arc::new(shot.png.clone())), look.detail),
                    Part::Text(self.template("page_som").to_string()),
                ],
                _ => plain(),
            },
        }
    }

    pub fn policy(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        look: impl Into<Look>,
    ) -> Vec<Message> {
        let mut parts = self.prefix("policy_system", ctx, look.into());
        if !chain.is_empty() {
            parts.push(Part::Text(
                self.fill("imagined", &[("chain", &chain_text(chain))]),
            ));
        }
        vec![Message::user(parts)]
    }

    pub fn refiner(
        &self,
        ctx: &StepContext,
        candidates: &[Action],
        look: impl Into<Look>,
    ) -> Vec<Message> {
        let mut parts = self.prefix("refiner_system", ctx, look.into());
        let list = candidates
            .iter()
            .enumerate()
            .map(|(i, a)| {
                format!(
                    "{i}. {a}{}",
                    describe_target(a, &ctx.observation)
                        .map(|t| format!("  ({t})"))
                        .unwrap_or_default()
                )
            })
            .collect::<Vec<_>>()
            .join("\n");
        parts.push(Part::Text(
            self.fill("refiner_user", &[("candidates", &list)]),
        ));
        vec![Message::user(parts)]
    }

    pub fn world_model(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        action: &Action,
        look: impl Into<Look>,
    ) -> Vec<Message> {
        let mut parts = self.prefix("world_model_system", ctx, look.into());
        let chain_block = if chain.is_empty() {
            String::new()
        } else {
            format!("EARLIER IMAGINED ACTIONS:\n{}\n", chain_text(chain))
        };
        let target = describe_target(action, &ctx.observation)
            .map(|t| format!("It acts on {t}."))
            .unwrap_or_default();
        parts.push(Part::Text(self.fill(
            "world_model_user",
            &[
                ("chain", &chain_block),
                ("action", &action.to_string()),
                ("target", &target),
            ],
        )));
        vec![Message::user(parts)]
    }

    /// The Dreamer-7B form: the screenshot and one sentence, no system
    /// prompt; `description` is [`action_description`]'s wording. Always
    /// the plain screenshot: Dreamer-7B was trained on unmarked pages.
    pub fn world_model_dreamer(
        &self,
        ctx: &StepContext,
        description: &str,
        look: impl Into<Look>,
    ) -> Vec<Message> {
        let look = look.into();
        let mut parts = Vec::new();
        if let Some(png) = ctx
            .screenshot
            .as_ref()
            .filter(|_| look.sight != Sight::TextOnly)
        {
            parts.push(image(png, look.detail));
        }
        parts.push(Part::Text(
            self.fill("world_model_dreamer", &[("description", description)]),
        ));
        vec![Message::user(parts)]
    }

    pub fn reward(
        &self,
        ctx: &StepContext,
        trajectory: &[ImaginedStep],
        look: impl Into<Look>,
    ) -> Vec<Message> {
        let mut parts = self.prefix("reward_system", ctx, look.into());
        parts.push(Part::Text(
            self.fill("reward_user", &[("trajectory", &chain_text(trajectory))]),
        ));
        vec![Message::user(parts)]
    }

    /// The tree search's value function: the reward model's instructions,
    /// asked about the real current page instead of an imagined trajectory.
    pub fn value(&self, ctx: &StepContext, look: impl Into<Look>) -> Vec<Message> {
        let mut parts = self.prefix("reward_system", ctx, look.into());
        parts.push(Part::Text(self.fill("value_user", &[])));
        vec![Message::user(parts)]
    }
}

/// The explorer's templates (`dreamscope explore`), filled here so a
/// prompt directory overrides them like every other template.
impl Prompts {
    pub fn describer_system(&self) -> String {
        self.fill("describer_system", &[])
    }

    pub fn describer_user(
        &self,
        action: &str,
        element: &str,
        url_before: &str,
        url_after: &str,
        difference: &str,
    ) -> String {
        self.fill(
            "describer_user",
            &[
                ("action", action),
                ("element", element),
                ("url_before", url_before),
                ("url_after", url_after),
                ("difference", difference),
            ],
        )
    }

    pub fn explore_query(&self, url: &str, title: &str, field: &str) -> String {
        self.fill(
            "explore_query",
            &[("url", url), ("title", title), ("field", field)],
        )
    }
}

fn image(png: &Png, detail: ImageDetail) -> Part {
    Part::Image {
        png: png.clone(),
        detail,
    }
}

/// `1. click [3]\n   predicted: ...` lines.
pub fn chain_text(chain: &[ImaginedStep]) -> String {
    chain
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let change = s.change.trim();
            if change.is_empty() {
                format!("{}. {}", i + 1, s.action)
            } else {
                format!("{}. {}\n   Predicted change: {change}", i + 1, s.action)
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// `the button "Add to cart"` for an action's element.
pub fn describe_target(action: &Action, obs: &Observation) -> Option<String> {
    let el = obs.element(action.element()?)?;
    Some(format!("the {} \"{}\"", el.role, el.name))
}

/// A referring description of an action, as Dreamer-7B's training data words it.
pub fn action_description(action: &Action, obs: &Observation) -> String {
    let target = describe_target(action, obs).unwrap_or_else(|| "the page".into());
    match action {
        Action::Click { .. } => format!("clicking on {target}"),
        Action::Hover { .. } => format!("hovering over {target}"),
        Action::Type { text, enter, .. } => format!(
            "typing \"{text}\" into {target}{}",
            if *enter { " and pressing Enter" } else { "" }
        ),
        Action::Select { option, .. } => format!("selecting \"{option}\" in {target}"),
        Action::Press { keys } => format!("pressing {keys}"),
        Action::Scroll { direction } => format!("scrolling {}", direction.as_str()),
        Action::Goto { url } => format!("going to {url}"),
        Action::GoBack => "going back to the previous page".into(),
        Action::GoForward => "going forward to the next page".into(),
        Action::NewTab => "opening a new tab".into(),
        Action::TabFocus { index } => format!("switching to tab {index}"),
        Action::CloseTab => "closing the current tab".into(),
        Action::Stop { .. } => "stopping".into(),
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::domain::{Element, ElementId};

    fn ctx() -> StepContext {
        StepContext {
            task: "Buy a red hat".into(),
            observation: Arc::new(Observation {
                url: "http://shop/".into(),
                title: "Shop".into(),
                elements: vec![Element {
                    id: Some(ElementId(3)),
                    role: "button".into(),
                    name: "Add to cart".into(),
                    ..Element::default()
                }],
                ..Observation::default()
            }),
            screenshot: Some(Png(Arc::new(vec![1, 2]))),
            history: vec!["click [1]".into()],
        }
    }

    #[test]
    fn every_builtin_template_exists_and_fills() {
        for name in NAMES {
            assert!(!builtin(name).trim().is_empty(), "{name}");
        }
        let p = Prompts::default();
        let c = p.context(&ctx());
        assert!(
            c.contains("OBJECTIVE: Buy a red hat")
                && c.contains("1. click [1]")
                && c.contains("[3] [button] [Add to cart]")
        );
        assert!(!c.contains("{{"));
    }

    #[test]
    fn requests_of_a_role_share_everything_but_their_tail() {
        let p = Prompts::default();
        let a = p.world_model(
            &ctx(),
            &[],
            &Action::Click { id: ElementId(3) },
            ImageDetail::Auto,
        );
        let b = p.world_model(
            &ctx(),
            &[],
            &Action::Scroll {
                direction: crate::domain::ScrollDirection::Down,
            },
            ImageDetail::Auto,
        );
        assert_eq!(a.len(), 1, "one user message, no system message in front");
        let (pa, pb) = (&a[0].parts, &b[0].parts);
        assert_eq!(
            pa[..3],
            pb[..3],
            "same context text, screenshot and instructions first"
        );
        assert_ne!(pa[3], pb[3], "the action comes last");
        let text = a[0].text();
        assert!(
            text.contains("ACTION: click [3]") && text.contains("the button \"Add to cart\""),
            "{text}"
        );
    }

    #[test]
    fn every_role_begins_with_the_same_context_and_screenshot() {
        let (p, c) = (Prompts::default(), ctx());
        let click = Action::Click { id: ElementId(3) };
        let requests = [
            p.policy(&c, &[], ImageDetail::Auto),
            p.refiner(&c, std::slice::from_ref(&click), ImageDetail::Auto),
            p.world_model(&c, &[], &click, ImageDetail::Auto),
            p.reward(&c, &[], ImageDetail::Auto),
        ];
        for r in &requests {
            assert_eq!(r[0].parts[..2], requests[0][0].parts[..2]);
            assert!(matches!(r[0].parts[1], Part::Image { .. }));
        }
        let instructions = |m: &[Message]| m[0].parts[2].clone();
        assert_ne!(instructions(&requests[0]), instructions(&requests[3]));
    }

    fn look(sight: Sight) -> Look {
        Look {
            sight,
            detail: ImageDetail::Auto,
        }
    }

    #[test]
    fn a_text_only_look_has_no_image_and_says_the_page_is_text() {
        let (p, c) = (Prompts::default(), ctx());
        let click = Action::Click { id: ElementId(3) };
        for m in [
            p.policy(&c, &[], look(Sight::TextOnly)),
            p.refiner(&c, std::slice::from_ref(&click), look(Sight::TextOnly)),
            p.world_model(&c, &[], &click, look(Sight::TextOnly)),
            p.reward(&c, &[], look(Sight::TextOnly)),
            p.world_model_dreamer(&c, "clicking", look(Sight::TextOnly)),
        ] {
            assert!(
                m[0].parts.iter().all(|part| matches!(part, Part::Text(_))),
                "{m:?}"
            );
        }
        let text = p.policy(&c, &[], look(Sight::TextOnly))[0].text();
        assert!(
            text.contains("THE PAGE IS GIVEN AS TEXT ONLY")
                && text.contains("[3] [button] [Add to cart]"),
            "{text}"
        );
    }

    #[test]
    fn a_set_of_mark_look_sends_the_marked_picture_and_explains_the_marks() {
        let p = Prompts::default();
        let mut c = ctx();
        let mut obs = (*c.observation).clone();
        obs.som_screenshot = Some(crate::domain::Screenshot { png: vec![9, 9, 9] });
        c.observation = Arc::new(obs);
        let m = p.policy(&c, &[], look(Sight::SetOfMark));
        let Part::Image { png, .. } = &m[0].parts[1] else {
            panic!("the picture follows the context: {m:?}");
        };
        assert_eq!(png.0.as_slice(), &[9, 9, 9], "the marked screenshot");
        assert!(m[0].text().contains("Set-of-Mark"), "{}", m[0].text());
        let plain = p.policy(&c, &[], look(Sight::Screenshot));
        assert!(!plain[0].text().contains("Set-of-Mark"));
        let dreamer = p.world_model_dreamer(&c, "clicking", look(Sight::SetOfMark));
        assert!(
            matches!(&dreamer[0].parts[0], Part::Image { png, .. } if png.0.as_slice() == [1, 2]),
            "Dreamer-7B gets the plain screenshot"
        );
        // Without a marked picture in the step, the plain one and no note.
        let fallback = p.policy(&ctx(), &[], look(Sight::SetOfMark));
        assert!(
            matches!(&fallback[0].parts[1], Part::Image { png, .. } if png.0.as_slice() == [1, 2])
        );
        assert!(!fallback[0].text().contains("Set-of-Mark"));
    }

    #[test]
    fn the_dreamer_form_is_one_sentence_with_the_screenshot() {
        let c = ctx();
        let description = action_description(&Action::Click { id: ElementId(3) }, &c.observation);
        let m = Prompts::default().world_model_dreamer(&c, &description, ImageDetail::Auto);
        assert_eq!(m.len(), 1);
        assert!(matches!(m[0].parts[0], Part::Image { .. }));
        assert_eq!(
            m[0].text().trim(),
            "Describe what you would see on this page after clicking on the button \"Add to cart\"."
        );
    }

    #[test]
    fn overrides_are_checked() {
        let mut o = BTreeMap::new();
        o.insert(
            "reward_user".to_string(),
            "Trajectory: {{trajectory}} for {{task}}".to_string(),
        );
        let e = Prompts::with_overrides(o).unwrap_err().to_string();
        assert!(
            e.contains("{{task}}") && e.contains("{{trajectory}}"),
            "{e}"
        );
        let mut o = BTreeMap::new();
        o.insert("nonsense".to_string(), "x".to_string());
        assert!(Prompts::with_overrides(o).is_err());
        let mut o = BTreeMap::new();
        o.insert("reward_user".to_string(), "T: {{trajectory}}".to_string());
        let p = Prompts::with_overrides(o).unwrap();
        let m = p.reward(&ctx(), &[], ImageDetail::Auto);
        assert!(m[0].text().ends_with("T: "), "{}", m[0].text());
    }
}
