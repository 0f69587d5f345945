//! The paper's appendix instructions, each with the phrase of ours that
//! carries it in a default prompt.

/// One instruction of the paper's appendix, where our default prompt gives
/// it, and a phrase of ours that carries it. The README's fidelity table
/// lists these rows and the tests check each phrase in the rendered default
/// prompt of its role, so neither can drift from the templates unnoticed.
#[derive(Debug, Clone, Copy)]
pub struct Instruction {
    /// `policy`, `imagined`, `refiner`, `world_model`, `dreamer`, `reward` or `rerank`.
    pub role: &'static str,
    /// The template that carries it, or the source file for text the code
    /// writes itself.
    pub template: &'static str,
    /// The paper's instruction, paraphrased.
    pub rule: &'static str,
    /// Text of the default template that carries it.
    pub phrase: &'static str,
}

const fn rule(
    role: &'static str,
    template: &'static str,
    rule: &'static str,
    phrase: &'static str,
) -> Instruction {
    Instruction {
        role,
        template,
        rule,
        phrase,
    }
}

#[rustfmt::skip]
pub const INSTRUCTIONS: &[Instruction] = &[
    rule("policy", "policy_system", "the agent's role: a browser agent working for a user", "operates a web browser for a user"),
    rule("policy", "policy_system", "the element list format, static text with an empty id", "`[] [StaticText] [Free shipping]`"),
    rule("policy", "policy_system", "the screenshot, the URL and the open tabs are given", "the open tabs"),
    rule("policy", "policy_system", "the previous actions help track progress", "they tell you how far you have got"),
    rule("policy", "policy_system", "every action and what it does", "`go_forward`: undo a `go_back`"),
    rule("policy", "policy_system", "type presses Enter unless told [0]", "Enter is pressed afterwards unless you add a last `[0]`"),
    rule("policy", "policy_system", "stop [answer], with the answer in the brackets", "put the answer between the brackets"),
    rule("policy", "policy_system", "stop [N/A] when the objective cannot be achieved", "`stop [N/A]`"),
    rule("policy", "policy_system", "only an action valid for the current observation", "Issue only an action that is possible on the current page"),
    rule("policy", "policy_system", "one action at a time", "Issue exactly one action per answer"),
    rule("policy", "policy_system", "reason step by step, following the examples", "Reason step by step, as the examples below do"),
    rule("policy", "policy_system", "the fixed lead-in phrase, then the action in a code span", "\"In summary, the next action I will perform is\" followed by the action inside a code span"),
    rule("policy", "policy_system", "stop once the objective is achieved, nothing after stop", "write nothing after the stop action"),
    rule("policy", "policy_system", "worked examples (three of our own)", "Example 3"),
    rule("policy", "policy_system", "ours: a browser dialog holds the page until it is answered", "Until it is answered nothing else on the page can be used"),
    rule("policy", "policy_system", "ours: accept_dialog [text] presses OK (a prompt's answer), dismiss_dialog presses Cancel", "`dismiss_dialog`: press its Cancel button"),
    rule("imagined", "imagined", "the imagined next action as a sentence naming operation and element", "one short sentence that says the operation and the element it acts on"),
    rule("imagined", "imagined", "stay faithful to the imagined page", "Stay faithful to the imagined page"),
    rule("imagined", "imagined", "do not repeat earlier imagined actions", "Do not repeat an action that was already imagined"),
    rule("refiner", "refiner_system", "filter the candidates, do not choose the best", "You do not pick the best one. Your job is to filter"),
    rule("refiner", "refiner_system", "keep every action that could possibly help", "Keep every candidate that could possibly help"),
    rule("refiner", "refiner_system", "the agent acts over several steps; keep indirect actions", "Some actions look indirect at first sight"),
    rule("refiner", "refiner_system", "one clearly best and the rest clearly irrelevant: keep only it, sparingly", "every other one is clearly irrelevant may you keep that one alone; do this rarely"),
    rule("refiner", "refiner_system", "select at least one action", "Always keep at least one candidate"),
    rule("refiner", "refiner_system", "evaluate each candidate as action: ... rationale: ...", "`action: <the candidate> rationale:"),
    rule("refiner", "refiner_system", "end with the indices from 0, semicolons, no spaces", "Selected actions: 0;2;3"),
    rule("world_model", "world_model_system", "predict the effect of the action on the page in the screenshot", "You predict how a web page reacts to an action"),
    rule("world_model", "world_model_system", "earlier imagined actions and their changes are applied first", "actions already imagined on this page, in order, each with the changes predicted for it"),
    rule("world_model", "world_model_system", "elements that appear, disappear, change", "which elements appear"),
    rule("world_model", "world_model_system", "as comprehensive and detailed as possible", "Be as complete and detailed as you can"),
    rule("world_model", "world_model_system", "ours: answering a dialog closes it, and the page goes on or leaves it undone", "the dialog closes, and the page carries on with what it asked about or leaves it undone"),
    rule("world_model", "world_model_system", "output only State changes: ...", "Answer with `State changes:` followed by the prediction, and write nothing else"),
    rule("dreamer", "world_model_dreamer", "Dreamer-7B: the screenshot and one sentence about the action", "Describe what you would see on this page after"),
    rule("dreamer", "prompts.rs", "Dreamer-7B at H >= 2: the earlier predicted changes too", "These changes already happened to this page"),
    rule("reward", "reward_system", "judge whether the simulated trajectory succeeds", "Decide whether the simulated steps end with the objective achieved"),
    rule("reward", "reward_system", "the predicted state is the current page plus all predicted changes", "the current page with all the predicted changes applied in order"),
    rule("reward", "reward_system", "if not, whether it is on the right track", "whether the simulated steps are on the right track towards success"),
    rule("reward", "reward_system", "the changes come from a world model and may not be faithful", "the predicted changes come from the agent's world model, not from the real site"),
    rule("reward", "reward_system", "an action may not even exist on the real site", "may not even exist on the real site"),
    rule("reward", "reward_system", "unreasonable changes mean probably failure", "when the predicted changes are not plausible for this page, the trajectory most likely fails"),
    rule("reward", "reward_system", "the answer format", "Status: \"success\" or \"failure\"\nOn the right track to success: \"yes\" or \"no\""),
    rule("rerank", "rerank_system", "its own prompt: the model cannot predict the future", "you cannot see the future"),
    rule("rerank", "rerank_system", "judge from the current page and the proposed action alone", "judge from the current page and the proposed action alone"),
    rule("rerank", "rerank_system", "the reward's answer format", "Status: \"success\" or \"failure\"\nOn the right track to success: \"yes\" or \"no\""),
    rule("value", "value_system", "tree search: judge the real state after the agent's actions, and the right track", "decide whether the agent is on the right track towards success from here"),
    rule("value", "value_system", "tree search: an information task succeeds only with a stop carrying the answer", "done only when the agent's last action is a stop whose answer gives the information asked for"),
    rule("value", "value_system", "tree search: a navigation task by the page reached, not by an answer naming it", "Naming the page in an answer does not count"),
    rule("value", "value_system", "tree search: a state change only once committed (a form not submitted fails)", "Filling in a form without submitting it is a failure"),
    rule("value", "prompts.rs", "tree search: the last few screenshots, the current page last", "the pages the agent passed through just before this one"),
    rule("value", "prompts.rs", "tree search: the task's type given, or read from its wording", "decide from the objective's wording which of the three types"),
    rule("value", "value_system", "tree search: the reward's answer format", "Status: \"success\" or \"failure\"\nOn the right track to success: \"yes\" or \"no\""),
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::prompts::fixtures::rendered;
    use crate::planner::prompts::{NAMES, builtin};

    #[test]
    fn each_roles_default_prompt_carries_every_instruction_of_the_appendix() {
        for i in INSTRUCTIONS {
            // A phrase the code writes (not a template) names its file.
            assert!(
                !NAMES.contains(&i.template) || builtin(i.template).contains(i.phrase),
                "template {} lacks {:?}",
                i.template,
                i.phrase
            );
            let text = rendered(i.role);
            assert!(
                text.contains(i.phrase),
                "the {} request lacks \"{}\" ({}):\n{text}",
                i.role,
                i.phrase,
                i.rule
            );
        }
        for role in [
            "policy",
            "imagined",
            "refiner",
            "world_model",
            "dreamer",
            "reward",
            "rerank",
            "value",
        ] {
            assert!(
                INSTRUCTIONS.iter().any(|i| i.role == role),
                "{role} has no instruction listed"
            );
        }
    }

    #[test]
    fn the_readme_fidelity_table_lists_every_instruction() {
        let readme = include_str!("../../../README.md");
        for i in INSTRUCTIONS {
            assert!(
                readme.contains(i.rule),
                "README's fidelity table lacks the rule {:?}",
                i.rule
            );
        }
    }
}
