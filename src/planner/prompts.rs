//! Prompt templates (our own words, carrying every instruction of the
//! paper's appendix; [`INSTRUCTIONS`] lists them) and how requests are laid
//! out.
//!
//! Every request of a step, whatever its role, begins with the page (URL,
//! tabs, elements, then the screenshot), continues with the role's
//! instructions (the `*_system` templates) and ends with what only that role
//! sees: the objective and the real history for the policy, refiner, reward
//! and rerank; the action and the imagined chain for the world model, which
//! never sees the task or the real history (told the goal, a world model
//! predicts the outcomes the goal hopes for). Providers that cache prompt
//! prefixes (OpenAI, vLLM) then serve the page, the largest part of every
//! request, from cache. The instructions are not a system message because a
//! system message comes first, and would end the shared prefix at its first
//! character.

//!
//! This module lays the requests out; the templates and their overrides are
//! in `templates`, the appendix's instructions in `instructions`, and the
//! words for actions and imagined chains in `wording`.

#[cfg(test)]
mod fixtures;
mod instructions;
mod templates;
mod wording;

use std::collections::BTreeMap;

use crate::domain::{Action, ImaginedStep};
use crate::llm::{ImageDetail, Message, Part, Png};

use super::roles::{ImaginedAction, StepContext, TaskType, ValueQuery};

pub use self::instructions::{INSTRUCTIONS, Instruction};
pub use self::templates::{NAMES, PromptError, builtin, placeholders};
use self::wording::step_description;
pub use self::wording::{action_description, chain_text, describe_target};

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
pub struct Vision {
    pub sight: Sight,
    pub detail: ImageDetail,
}

impl From<ImageDetail> for Vision {
    fn from(detail: ImageDetail) -> Vision {
        Vision {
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
    /// The page as every request of a step begins: URL, tabs, elements.
    pub fn page(&self, ctx: &StepContext) -> String {
        self.fill("page", &[("observation", &ctx.observation.to_string())])
    }

    /// What the policy, refiner, reward and rerank see after their
    /// instructions, and the world model never: the objective and the
    /// actions really taken.
    pub fn objective(&self, ctx: &StepContext) -> String {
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
        self.fill("objective", &[("task", &ctx.task), ("history", &history)])
    }

    /// The objective, then the images the task comes with: a role that
    /// sees gets them with a line saying they belong to the task; a
    /// text-only one is told how many there are, so it does not read the
    /// objective's "this image" as pointing at the page.
    fn objective_parts(&self, ctx: &StepContext, vision: Vision) -> Vec<Part> {
        let mut parts = vec![Part::Text(self.objective(ctx))];
        let n = ctx.task_images.len();
        if n == 0 {
            return parts;
        }
        if vision.sight == Sight::TextOnly {
            parts.push(Part::Text(format!(
                "The task also includes {n} image(s) that you cannot see here; go by the objective's words about them."
            )));
        } else {
            parts.push(Part::Text(format!(
                "The next {n} image(s) are part of the task, given with the objective (they are not the page)."
            )));
            parts.extend(ctx.task_images.iter().map(|png| image(png, vision.detail)));
        }
        parts
    }

    /// The page and its picture (the prefix every role that looks the same
    /// way shares), then the role's instructions; the caller appends what
    /// only its role sees.
    fn prefix(&self, instructions: &str, ctx: &StepContext, vision: Vision) -> Vec<Part> {
        let mut parts = vec![Part::Text(self.page(ctx))];
        parts.extend(self.picture(ctx, vision));
        parts.push(Part::Text(self.template(instructions).to_string()));
        parts
    }

    /// The page's picture as `vision` asks for it, with the note that explains
    /// a marked picture or the lack of one.
    fn picture(&self, ctx: &StepContext, vision: Vision) -> Vec<Part> {
        let plain = || {
            ctx.screenshot
                .iter()
                .map(|png| image(png, vision.detail))
                .collect()
        };
        match vision.sight {
            Sight::Screenshot => plain(),
            Sight::TextOnly => vec![Part::Text(self.template("page_text_only").to_string())],
            Sight::SetOfMark => match &ctx.observation.som_screenshot {
                Some(shot) if !shot.png.is_empty() => vec![
                    image(&Png(std::sync::Arc::new(shot.png.clone())), vision.detail),
                    Part::Text(self.template("page_som").to_string()),
                ],
                _ => plain(),
            },
        }
    }

    /// The policy's request; with a non-empty `chain` the imagined policy's,
    /// which names its next action in words (the imagined page has no ids).
    pub fn policy(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        vision: impl Into<Vision>,
    ) -> Vec<Message> {
        let vision = vision.into();
        let mut parts = self.prefix("policy_system", ctx, vision);
        parts.extend(self.objective_parts(ctx, vision));
        if !chain.is_empty() {
            parts.push(Part::Text(self.fill(
                "imagined",
                &[("chain", &chain_text(chain, &ctx.observation))],
            )));
        }
        vec![Message::user(parts)]
    }

    pub fn refiner(
        &self,
        ctx: &StepContext,
        candidates: &[Action],
        vision: impl Into<Vision>,
    ) -> Vec<Message> {
        let vision = vision.into();
        let mut parts = self.prefix("refiner_system", ctx, vision);
        parts.extend(self.objective_parts(ctx, vision));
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

    /// The world model's request: the page, its instructions, the imagined
    /// chain and the action. Neither the task nor the real history.
    pub fn world_model(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        action: &ImaginedAction,
        vision: impl Into<Vision>,
    ) -> Vec<Message> {
        let mut parts = self.prefix("world_model_system", ctx, vision.into());
        let chain_block = if chain.is_empty() {
            String::new()
        } else {
            format!(
                "EARLIER IMAGINED ACTIONS (in order; assume they happened):\n{}\n\n",
                chain_text(chain, &ctx.observation)
            )
        };
        let (action, target) = match action {
            ImaginedAction::Real(a) => (
                a.to_string(),
                describe_target(a, &ctx.observation)
                    .map(|t| format!("It acts on {t}."))
                    .unwrap_or_default(),
            ),
            ImaginedAction::Said(sentence) => (sentence.clone(), String::new()),
        };
        parts.push(Part::Text(self.fill(
            "world_model_user",
            &[
                ("chain", &chain_block),
                ("action", &action),
                ("target", &target),
            ],
        )));
        vec![Message::user(parts)]
    }

    /// The Dreamer-7B form: the screenshot and one sentence, no system
    /// prompt; `description` is [`action_description`]'s wording, and the
    /// changes predicted for the imagined `chain` come first. Always the
    /// plain screenshot: Dreamer-7B was trained on unmarked pages.
    pub fn world_model_dreamer(
        &self,
        ctx: &StepContext,
        chain: &[ImaginedStep],
        description: &str,
        vision: impl Into<Vision>,
    ) -> Vec<Message> {
        let vision = vision.into();
        let mut parts = Vec::new();
        if let Some(png) = ctx
            .screenshot
            .as_ref()
            .filter(|_| vision.sight != Sight::TextOnly)
        {
            parts.push(image(png, vision.detail));
        }
        let earlier = if chain.is_empty() {
            String::new()
        } else {
            let steps = chain
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    format!(
                        "{}. After {}: {}",
                        i + 1,
                        step_description(s, &ctx.observation),
                        s.change.trim()
                    )
                })
                .collect::<Vec<_>>()
                .join("\n");
            format!("These changes already happened to this page, in order:\n{steps}\n")
        };
        parts.push(Part::Text(self.fill(
            "world_model_dreamer",
            &[("earlier", &earlier), ("description", description)],
        )));
        vec![Message::user(parts)]
    }

    pub fn reward(
        &self,
        ctx: &StepContext,
        trajectory: &[ImaginedStep],
        vision: impl Into<Vision>,
    ) -> Vec<Message> {
        let vision = vision.into();
        let mut parts = self.prefix("reward_system", ctx, vision);
        parts.extend(self.objective_parts(ctx, vision));
        parts.push(Part::Text(self.fill(
            "reward_user",
            &[("trajectory", &chain_text(trajectory, &ctx.observation))],
        )));
        vec![Message::user(parts)]
    }

    /// The `rerank` baseline's request: one candidate judged from the
    /// current page alone, told that nothing predicts its effect.
    pub fn rerank(
        &self,
        ctx: &StepContext,
        action: &Action,
        vision: impl Into<Vision>,
    ) -> Vec<Message> {
        let vision = vision.into();
        let mut parts = self.prefix("rerank_system", ctx, vision);
        parts.extend(self.objective_parts(ctx, vision));
        let target = describe_target(action, &ctx.observation)
            .map(|t| format!("It acts on {t}."))
            .unwrap_or_default();
        parts.push(Part::Text(self.fill(
            "rerank_user",
            &[("action", &action.to_string()), ("target", &target)],
        )));
        vec![Message::user(parts)]
    }

    /// The tree search's value function: the real current page judged by
    /// the rule of the task's type. The earlier pages' pictures come after
    /// the page text and before the current one, so the current page is
    /// always the last picture.
    pub fn value(
        &self,
        ctx: &StepContext,
        query: &ValueQuery,
        vision: impl Into<Vision>,
    ) -> Vec<Message> {
        let vision = vision.into();
        let mut parts = vec![Part::Text(self.page(ctx))];
        if !query.earlier.is_empty() && vision.sight != Sight::TextOnly {
            parts.push(Part::Text(format!(
                "The next {} picture(s) show the pages the agent passed through just before this one, oldest first; the last picture is the current page.",
                query.earlier.len()
            )));
            parts.extend(query.earlier.iter().map(|png| image(png, vision.detail)));
        }
        parts.extend(self.picture(ctx, vision));
        parts.push(Part::Text(self.template("value_system").to_string()));
        parts.extend(self.objective_parts(ctx, vision));
        let task_type = match query.task_type {
            Some(TaskType::Info) => "information task (rule 1)",
            Some(TaskType::Navigation) => "navigation task (rule 2)",
            Some(TaskType::State) => "state-changing task (rule 3)",
            None => {
                "not given: decide from the objective's wording which of the three types it is (a question, or asking to be told or shown a fact, is an information task; asking to be taken to a page is navigation; asking for anything on the site to be added, bought, posted, changed or removed is state-changing), say which in your thoughts, and judge by that type's rule"
            }
        };
        let response = match &query.answer {
            Some(answer) => format!("stop [{answer}]"),
            None => "none: the agent has not stopped".to_string(),
        };
        parts.push(Part::Text(self.fill(
            "value_user",
            &[("task_type", task_type), ("response", &response)],
        )));
        vec![Message::user(parts)]
    }
}

/// The explorer's templates (`dreamscope explore`), filled here so a
/// prompt directory overrides them like every other template.
impl Prompts {
    /// The request that names the element acted on (the screenshot before,
    /// with the element boxed, comes first).
    pub fn describer_element(&self, action: &str, element: &str, url: &str) -> String {
        self.fill(
            "describer_element",
            &[("action", action), ("element", element), ("url", url)],
        )
    }

    /// The request that describes the change (both screenshots come first).
    pub fn describer_change(
        &self,
        action: &str,
        element: &str,
        url_before: &str,
        url_after: &str,
        difference: &str,
    ) -> String {
        self.fill(
            "describer_change",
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

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::fixtures::{ctx, rendered};
    use super::*;
    use crate::domain::ElementId;

    #[test]
    fn requests_of_a_role_share_everything_but_their_tail() {
        let p = Prompts::default();
        let a = p.world_model(
            &ctx(),
            &[],
            &ImaginedAction::Real(Action::Click { id: ElementId(3) }),
            ImageDetail::Auto,
        );
        let b = p.world_model(
            &ctx(),
            &[],
            &ImaginedAction::Real(Action::Scroll {
                direction: crate::domain::ScrollDirection::Down,
            }),
            ImageDetail::Auto,
        );
        assert_eq!(a.len(), 1, "one user message, no system message in front");
        let (pa, pb) = (&a[0].parts, &b[0].parts);
        assert_eq!(
            pa[..3],
            pb[..3],
            "same page text, screenshot and instructions first"
        );
        assert_ne!(pa[3], pb[3], "the action comes last");
        let text = a[0].text();
        assert!(
            text.contains("ACTION: click [3]") && text.contains("the button \"Add to cart\""),
            "{text}"
        );
    }

    #[test]
    fn every_role_begins_with_the_same_page_and_screenshot() {
        let (p, c) = (Prompts::default(), ctx());
        let click = Action::Click { id: ElementId(3) };
        let requests = [
            p.policy(&c, &[], ImageDetail::Auto),
            p.refiner(&c, std::slice::from_ref(&click), ImageDetail::Auto),
            p.world_model(
                &c,
                &[],
                &ImaginedAction::Real(click.clone()),
                ImageDetail::Auto,
            ),
            p.reward(&c, &[], ImageDetail::Auto),
            p.rerank(&c, &click, ImageDetail::Auto),
        ];
        for r in &requests {
            assert_eq!(r[0].parts[..2], requests[0][0].parts[..2]);
            assert!(matches!(r[0].parts[1], Part::Image { .. }));
        }
        let instructions = |m: &[Message]| m[0].parts[2].clone();
        assert_ne!(instructions(&requests[0]), instructions(&requests[3]));
    }

    #[test]
    fn a_seeing_role_gets_the_task_s_images_after_the_objective_and_a_text_role_is_told_of_them() {
        let p = Prompts::default();
        let cat = Png(Arc::new(b"\x89PNG cat".to_vec()));
        let c = StepContext {
            task_images: Arc::from([cat.clone()]),
            ..ctx()
        };
        let seen = p.policy(&c, &[], ImageDetail::Auto);
        let parts = &seen[0].parts;
        let objective = parts
            .iter()
            .position(|x| matches!(x, Part::Text(t) if t.contains("OBJECTIVE: Buy a red hat")))
            .expect("the objective");
        assert!(
            matches!(&parts[objective + 1], Part::Text(t) if t.contains("part of the task")),
            "{:?}",
            parts[objective + 1]
        );
        assert!(
            matches!(&parts[objective + 2], Part::Image { png, .. } if *png == cat),
            "the task's image right after the line that introduces it"
        );
        let blind = p.policy(&c, &[], vision(Sight::TextOnly));
        assert!(
            !blind[0]
                .parts
                .iter()
                .any(|x| matches!(x, Part::Image { .. })),
            "a text-only role gets no image"
        );
        let text = blind[0].text();
        assert!(
            text.contains("includes 1 image(s) that you cannot see"),
            "{text}"
        );
        let without = p.policy(&ctx(), &[], vision(Sight::TextOnly))[0].text();
        assert!(!without.contains("image(s)"), "{without}");
    }

    fn vision(sight: Sight) -> Vision {
        Vision {
            sight,
            detail: ImageDetail::Auto,
        }
    }

    #[test]
    fn a_text_only_look_has_no_image_and_says_the_page_is_text() {
        let (p, c) = (Prompts::default(), ctx());
        let click = Action::Click { id: ElementId(3) };
        for m in [
            p.policy(&c, &[], vision(Sight::TextOnly)),
            p.refiner(&c, std::slice::from_ref(&click), vision(Sight::TextOnly)),
            p.world_model(
                &c,
                &[],
                &ImaginedAction::Real(click.clone()),
                vision(Sight::TextOnly),
            ),
            p.reward(&c, &[], vision(Sight::TextOnly)),
            p.rerank(&c, &click, vision(Sight::TextOnly)),
            p.world_model_dreamer(&c, &[], "clicking", vision(Sight::TextOnly)),
        ] {
            assert!(
                m[0].parts.iter().all(|part| matches!(part, Part::Text(_))),
                "{m:?}"
            );
        }
        let text = p.policy(&c, &[], vision(Sight::TextOnly))[0].text();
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
        let m = p.policy(&c, &[], vision(Sight::SetOfMark));
        let Part::Image { png, .. } = &m[0].parts[1] else {
            panic!("the picture follows the context: {m:?}");
        };
        assert_eq!(png.0.as_slice(), &[9, 9, 9], "the marked screenshot");
        assert!(m[0].text().contains("Set-of-Mark"), "{}", m[0].text());
        let plain = p.policy(&c, &[], vision(Sight::Screenshot));
        assert!(!plain[0].text().contains("Set-of-Mark"));
        let dreamer = p.world_model_dreamer(&c, &[], "clicking", vision(Sight::SetOfMark));
        assert!(
            matches!(&dreamer[0].parts[0], Part::Image { png, .. } if png.0.as_slice() == [1, 2]),
            "Dreamer-7B gets the plain screenshot"
        );
        // Without a marked picture in the step, the plain one and no note.
        let fallback = p.policy(&ctx(), &[], vision(Sight::SetOfMark));
        assert!(
            matches!(&fallback[0].parts[1], Part::Image { png, .. } if png.0.as_slice() == [1, 2])
        );
        assert!(!fallback[0].text().contains("Set-of-Mark"));
    }

    #[test]
    fn the_dreamer_form_is_one_sentence_with_the_screenshot() {
        let c = ctx();
        let description = action_description(&Action::Click { id: ElementId(3) }, &c.observation);
        let m = Prompts::default().world_model_dreamer(&c, &[], &description, ImageDetail::Auto);
        assert_eq!(m.len(), 1);
        assert!(matches!(m[0].parts[0], Part::Image { .. }));
        assert_eq!(
            m[0].text().trim(),
            "Describe what you would see on this page after clicking on the button \"Add to cart\"."
        );
    }

    #[test]
    fn the_world_model_never_sees_the_task_or_the_real_history() {
        let c = ctx();
        for role in ["world_model", "dreamer"] {
            let text = rendered(role);
            assert!(
                !text.contains(&c.task) && !text.contains("OBJECTIVE"),
                "{role}: {text}"
            );
            assert!(
                !text.contains("PREVIOUS ACTIONS") && !text.contains("1. click [1]"),
                "{role}: {text}"
            );
        }
        for role in ["policy", "refiner", "reward", "rerank"] {
            let text = rendered(role);
            assert!(
                text.contains("OBJECTIVE: Buy a red hat") && text.contains("1. click [1]"),
                "{role} sees the objective and the history: {text}"
            );
        }
    }

    #[test]
    fn the_refiner_is_not_told_to_drop_harmful_actions() {
        // Dropping "harmful" candidates could drop a purchase the task asks
        // for; what is risky is the gate's business, not the refiner's.
        let text = rendered("refiner").to_ascii_lowercase();
        assert!(!text.contains("harmful"), "{text}");
    }

    #[test]
    fn the_page_then_the_instructions_then_what_only_the_role_sees() {
        let (p, c) = (Prompts::default(), ctx());
        let m = p.reward(&c, &[], ImageDetail::Auto);
        let parts = &m[0].parts;
        let Part::Text(page) = &parts[0] else {
            panic!("the page comes first: {parts:?}")
        };
        assert!(page.starts_with("CURRENT PAGE") && page.contains("http://shop/"));
        assert!(matches!(parts[1], Part::Image { .. }));
        assert_eq!(parts[2], Part::Text(builtin("reward_system").to_string()));
        let Part::Text(tail) = &parts[3] else {
            panic!("{parts:?}")
        };
        assert!(tail.starts_with("OBJECTIVE: Buy a red hat"), "{tail}");
    }

    #[test]
    fn an_action_in_words_reaches_the_world_model_as_the_sentence() {
        let text = rendered("world_model");
        assert!(text.contains("ACTION: click the 'Checkout' link"), "{text}");
        assert!(
            text.contains("EARLIER IMAGINED ACTIONS")
                && text.contains("1. click [3] (the button \"Add to cart\")")
                && text.contains("Predicted change: The cart shows one item."),
            "{text}"
        );
        assert!(
            !text.contains("It acts on"),
            "no element of the real page: {text}"
        );
    }

    #[test]
    fn the_dreamer_form_gets_the_earlier_predicted_changes() {
        let text = rendered("dreamer");
        assert!(
            text.contains(
                "1. After clicking on the button \"Add to cart\": The cart shows one item."
            ) && text
                .trim_end()
                .ends_with("Describe what you would see on this page after clicking."),
            "{text}"
        );
    }

    #[test]
    fn rerank_has_a_prompt_of_its_own() {
        let text = rendered("rerank");
        assert!(
            text.contains("PROPOSED ACTION: click [3]")
                && text.contains("the button \"Add to cart\""),
            "{text}"
        );
        assert!(
            !text.contains(builtin("reward_system").trim()) && !text.contains("SIMULATED STEPS"),
            "{text}"
        );
    }

    #[test]
    fn the_value_prompt_gives_the_task_type_the_answer_and_the_current_page_last() {
        let (p, c) = (Prompts::default(), ctx());
        let query = ValueQuery {
            task_type: Some(TaskType::Info),
            answer: Some("19.99".into()),
            earlier: vec![Png(Arc::new(vec![7])), Png(Arc::new(vec![8]))],
        };
        let m = p.value(&c, &query, ImageDetail::Auto);
        let pictures: Vec<&[u8]> = m[0]
            .parts
            .iter()
            .filter_map(|part| match part {
                Part::Image { png, .. } => Some(png.0.as_slice()),
                Part::Text(_) => None,
            })
            .collect();
        assert_eq!(
            pictures,
            [&[7][..], &[8], &[1, 2]],
            "oldest first, the current page last"
        );
        let text = m[0].text();
        assert!(
            text.contains("TASK TYPE: information task (rule 1)")
                && text.contains("THE AGENT'S ANSWER TO THE USER: stop [19.99]")
                && text.contains("The next 2 picture(s)"),
            "{text}"
        );
        let unknown = p.value(&c, &ValueQuery::default(), ImageDetail::Auto)[0].text();
        assert!(
            unknown.contains("TASK TYPE: not given: decide from the objective's wording")
                && unknown.contains("none: the agent has not stopped")
                && !unknown.contains("picture(s) show"),
            "{unknown}"
        );
        assert!(
            !unknown.contains(builtin("reward_system").trim()),
            "its own rubric"
        );
    }
}
