//! The templates: their names, built-in texts (the `*.txt` files beside
//! this one), the placeholders each is filled with, and a prompt directory's
//! overrides, checked against those placeholders.

use std::collections::BTreeMap;

use super::Prompts;

/// The template names, which are also the file names (`NAME.txt`) a prompt
/// directory may override.
pub const NAMES: [&str; 20] = [
    "page",
    "objective",
    "policy_system",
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
    "rerank_system",
    "rerank_user",
    "value_system",
    "value_user",
    "describer_element",
    "describer_change",
    "explore_query",
];

/// The built-in text of template `name` (empty for an unknown name).
pub fn builtin(name: &str) -> &'static str {
    match name {
        "policy_system" => include_str!("policy_system.txt"),
        "page" => include_str!("page.txt"),
        "objective" => include_str!("objective.txt"),
        "page_text_only" => include_str!("page_text_only.txt"),
        "page_som" => include_str!("page_som.txt"),
        "imagined" => include_str!("imagined.txt"),
        "refiner_system" => include_str!("refiner_system.txt"),
        "refiner_user" => include_str!("refiner_user.txt"),
        "world_model_system" => include_str!("world_model_system.txt"),
        "world_model_user" => include_str!("world_model_user.txt"),
        "world_model_dreamer" => include_str!("world_model_dreamer.txt"),
        "reward_system" => include_str!("reward_system.txt"),
        "reward_user" => include_str!("reward_user.txt"),
        "rerank_system" => include_str!("rerank_system.txt"),
        "rerank_user" => include_str!("rerank_user.txt"),
        "value_system" => include_str!("value_system.txt"),
        "value_user" => include_str!("value_user.txt"),
        "describer_element" => include_str!("describer_element.txt"),
        "describer_change" => include_str!("describer_change.txt"),
        "explore_query" => include_str!("explore_query.txt"),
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
        "page" => &["observation"],
        "objective" => &["task", "history"],
        "imagined" => &["chain"],
        "refiner_user" => &["candidates"],
        "world_model_user" => &["chain", "action", "target"],
        "world_model_dreamer" => &["earlier", "description"],
        "reward_user" => &["trajectory"],
        "rerank_user" => &["action", "target"],
        "value_user" => &["task_type", "response"],
        "describer_element" => &["action", "element", "url"],
        "describer_change" => &["action", "element", "url_before", "url_after", "difference"],
        "explore_query" => &["url", "title", "field"],
        _ => &[],
    }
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

    pub(super) fn template(&self, name: &str) -> &str {
        self.overrides
            .get(name)
            .map(String::as_str)
            .unwrap_or_else(|| builtin(name))
    }

    pub(super) fn fill(&self, name: &str, values: &[(&str, &str)]) -> String {
        let mut out = self.template(name).to_string();
        for (key, value) in values {
            out = out.replace(&format!("{{{{{key}}}}}"), value);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::ImageDetail;
    use crate::planner::prompts::fixtures::ctx;

    #[test]
    fn every_builtin_template_exists_and_fills() {
        for name in NAMES {
            assert!(!builtin(name).trim().is_empty(), "{name}");
        }
        let p = Prompts::default();
        let (page, objective) = (p.page(&ctx()), p.objective(&ctx()));
        assert!(page.contains("[3] [button] [Add to cart]"), "{page}");
        assert!(
            objective.contains("OBJECTIVE: Buy a red hat") && objective.contains("1. click [1]"),
            "{objective}"
        );
        assert!(!page.contains("{{") && !objective.contains("{{"));
    }

    #[test]
    fn the_dumped_builtins_load_back_as_overrides() {
        // `dreamscope prompts --dump DIR` then `--prompts DIR` must work.
        let all = NAMES
            .iter()
            .map(|n| (n.to_string(), builtin(n).to_string()))
            .collect();
        let p = Prompts::with_overrides(all).unwrap();
        assert_eq!(
            p.reward(&ctx(), &[], ImageDetail::Auto),
            Prompts::default().reward(&ctx(), &[], ImageDetail::Auto)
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
