//! The gate between a decision and the browser: who may let an
//! action through, what counts as risky, and what is never allowed.
//!
//! This module weighs an action as a whole ([`assess`]); the rules it
//! weighs are in its parts: `navigation` (where an agent may never go),
//! `labels` (risks read from the observed page), `effects` (risks read
//! from what the browser says the action triggers), `dialog` (while a
//! JavaScript dialog holds the page), all sharing the vocabulary in `words`.

mod dialog;
mod effects;
#[cfg(test)]
mod fixtures;
mod labels;
mod navigation;
mod words;

use serde::Serialize;

pub use self::effects::effect_risks;
pub use self::labels::risks;
use self::navigation::{forbidden, forbidden_navigation, host_of};
use crate::domain::effects::ActionEffects;
use crate::domain::{Action, Candidate, Observation};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Autonomy {
    /// Ask before every action.
    Manual,
    /// Act alone unless an action is risky or the planner is unsure.
    Guarded,
    /// Never ask; still refuse what the rules forbid.
    Auto,
}

impl Autonomy {
    pub const ALL: &'static [Autonomy] = &[Autonomy::Manual, Autonomy::Guarded, Autonomy::Auto];

    /// The name sessions record and the command line takes.
    pub fn name(self) -> &'static str {
        match self {
            Autonomy::Manual => "manual",
            Autonomy::Guarded => "guarded",
            Autonomy::Auto => "auto",
        }
    }

    /// The autonomy a recorded name stands for.
    pub fn from_name(name: &str) -> Option<Autonomy> {
        Autonomy::ALL.iter().copied().find(|a| a.name() == name)
    }
}

impl std::fmt::Display for Autonomy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, Clone)]
pub struct GateRules {
    pub autonomy: Autonomy,
    /// Hosts navigation may reach (a host also allows its subdomains).
    pub allowed_domains: Vec<String>,
    /// Below this best value the planner counts as unsure.
    pub min_value: f64,
    /// Below this lead of the best over the second the planner counts as unsure.
    pub min_margin: f64,
}

impl GateRules {
    /// The default: the start URL's host is the allowed domain.
    pub fn for_start(autonomy: Autonomy, start_url: &str, extra: &[String]) -> GateRules {
        let mut allowed: Vec<String> = extra.iter().map(|d| d.trim().to_lowercase()).collect();
        if let Some(host) = host_of(start_url) {
            allowed.push(host);
        }
        GateRules {
            autonomy,
            allowed_domains: allowed,
            min_value: 0.25,
            min_margin: 0.05,
        }
    }

    fn allows_host(&self, host: &str) -> bool {
        let host = host.to_lowercase();
        self.allowed_domains
            .iter()
            .any(|d| host == *d || host.ends_with(&format!(".{d}")))
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(tag = "verdict", rename_all = "snake_case")]
pub enum GateVerdict {
    Execute,
    /// A person must decide; each reason says why.
    Ask {
        reasons: Vec<String>,
    },
    Refuse {
        reason: String,
    },
}

/// Whether the planner is unsure: the best value is low, or barely ahead.
pub fn doubts(candidates: &[Candidate], chosen: usize, rules: &GateRules) -> Vec<String> {
    let Some(best) = candidates.get(chosen).and_then(Candidate::value) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    if best < rules.min_value {
        out.push(format!("the best value is only {best:.2}"));
    }
    let second = candidates
        .iter()
        .enumerate()
        .filter(|(i, c)| *i != chosen && !c.refined_out)
        .filter_map(|(_, c)| c.value())
        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
    if let Some(second) = second
        && best - second < rules.min_margin
    {
        out.push(format!("the runner-up is close ({best:.2} vs {second:.2})"));
    }
    out
}

/// The gate's verdict on executing `action` (the planner's choice, `chosen`
/// among `candidates`, or a person's edit when `chosen` is `None`).
///
/// `effects` is what the browser says the action triggers; `None` when it
/// could not tell (the verdict then rests on the observed labels).
pub fn assess(
    action: &Action,
    obs: &Observation,
    effects: Option<&ActionEffects>,
    candidates: &[Candidate],
    chosen: Option<usize>,
    rules: &GateRules,
) -> GateVerdict {
    if let Some(reason) = dialog::refusal(action, obs) {
        return GateVerdict::Refuse { reason };
    }
    if let Action::Goto { url } = action
        && let Some(reason) = forbidden_navigation(url)
    {
        return GateVerdict::Refuse { reason };
    }
    let link = match action {
        Action::Click { id } => obs.element(*id).and_then(|e| e.href.clone()),
        _ => None,
    };
    let followed = effects.and_then(|e| e.navigates_to.clone());
    // A form sent to `javascript:` runs script, as such a link does.
    let sent_to = effects
        .filter(|e| e.submits)
        .and_then(|e| e.form.as_ref())
        .map(|f| f.action.clone());
    if let Some(reason) = link
        .iter()
        .chain(&followed)
        .chain(&sent_to)
        .find_map(|u| forbidden(u))
    {
        return GateVerdict::Refuse { reason };
    }
    let mut risky = risks(action, obs, rules);
    if let Some(effects) = effects {
        for r in effect_risks(action, effects, rules) {
            // The label rules may have said the same already: of a password
            // field, or of the very button a click submits the form with.
            let password =
                r.contains("password field") && risky.iter().any(|o| o.contains("password field"));
            let clicked = matches!(action, Action::Click { .. })
                && effects.submitter.as_deref().is_some_and(|s| {
                    r.starts_with(&format!("the click submits its form with \"{s}\""))
                        && risky.iter().any(|o| o.contains(&format!("\"{s}\"")))
                });
            if !(password || clicked) {
                risky.push(r);
            }
        }
    }
    risky.extend(dialog::acceptance_risks(action, obs, effects, rules));
    if rules.autonomy == Autonomy::Auto {
        // Auto acts on its own but never leaves the allowed domains.
        return match risky
            .into_iter()
            .find(|r| r.contains("outside the allowed domains"))
        {
            Some(reason) => GateVerdict::Refuse { reason },
            None => GateVerdict::Execute,
        };
    }
    let mut reasons = risky;
    if let Some(i) = chosen {
        reasons.extend(doubts(candidates, i, rules));
    }
    match rules.autonomy {
        Autonomy::Manual => {
            if reasons.is_empty() {
                reasons.push("manual autonomy asks before every action".into());
            }
            GateVerdict::Ask { reasons }
        }
        _ if reasons.is_empty() || action.is_stop() => GateVerdict::Execute,
        _ => GateVerdict::Ask { reasons },
    }
}

/// Why `url` may not be a run's start, if it may not: the same rule as for
/// `goto` and link targets, checked before the browser opens anything.
pub fn refused_start(url: &str) -> Option<String> {
    forbidden_navigation(url)
}

/// The verdict on `action` when no candidate has a value because a model
/// failed (`why`: "world model unavailable"): manual and guarded never act
/// on the prior alone, auto may. Refusals stand; `stop` touches nothing.
pub fn unvalued(
    action: &Action,
    verdict: GateVerdict,
    why: &str,
    rules: &GateRules,
) -> GateVerdict {
    if rules.autonomy == Autonomy::Auto {
        return verdict;
    }
    match verdict {
        GateVerdict::Refuse { .. } => verdict,
        GateVerdict::Execute if action.is_stop() => verdict,
        GateVerdict::Execute => GateVerdict::Ask {
            reasons: vec![why.to_string()],
        },
        GateVerdict::Ask { mut reasons } => {
            reasons.insert(0, why.to_string());
            GateVerdict::Ask { reasons }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::{click, guarded, page};
    use super::*;
    use crate::domain::{ScoreSample, Trajectory, TrajectoryState, Verdict};

    #[test]
    fn leaving_the_allowed_domains_is_risky_and_auto_refuses_it() {
        let v = assess(&click(2), &page(), None, &[], None, &guarded());
        assert!(matches!(v, GateVerdict::Ask { .. }), "{v:?}");
        let auto = GateRules {
            autonomy: Autonomy::Auto,
            ..guarded()
        };
        assert!(matches!(
            assess(&click(2), &page(), None, &[], None, &auto),
            GateVerdict::Refuse { .. }
        ));
        let goto = Action::Goto {
            url: "https://shop.example.com/".into(),
        };
        let allowing = GateRules::for_start(
            Autonomy::Auto,
            "http://127.0.0.1:8080/",
            &["example.com".into()],
        );
        assert_eq!(
            assess(&goto, &page(), None, &[], None, &allowing),
            GateVerdict::Execute,
            "subdomains of allowed domains"
        );
    }

    #[test]
    fn manual_always_asks_and_auto_never_does() {
        let manual = GateRules {
            autonomy: Autonomy::Manual,
            ..guarded()
        };
        assert!(matches!(
            assess(&click(1), &page(), None, &[], None, &manual),
            GateVerdict::Ask { .. }
        ));
        let auto = GateRules {
            autonomy: Autonomy::Auto,
            ..guarded()
        };
        assert_eq!(
            assess(&click(0), &page(), None, &[], None, &auto),
            GateVerdict::Execute
        );
    }

    fn valued(id: u32, value_success: bool) -> Candidate {
        Candidate {
            action: click(id),
            count: 1,
            prior: 0.5,
            first_seen: id as usize,
            refined_out: false,
            trajectories: vec![Trajectory {
                samples: vec![ScoreSample {
                    verdict: Some(if value_success {
                        Verdict::Success
                    } else {
                        Verdict::Failure
                    }),
                    on_track: Some(false),
                    reasoning: String::new(),
                    counts_zero: false,
                }],
                state: TrajectoryState::Scored,
                ..Trajectory::new()
            }],
            direct_samples: Vec::new(),
        }
    }

    #[test]
    fn an_unsure_planner_asks_in_guarded_mode() {
        let low = vec![valued(1, false), valued(5, false)];
        let v = assess(&click(1), &page(), None, &low, Some(0), &guarded());
        let GateVerdict::Ask { reasons } = v else {
            panic!("{v:?}")
        };
        assert!(
            reasons.iter().any(|r| r.contains("only 0.00")),
            "{reasons:?}"
        );
        assert!(
            reasons.iter().any(|r| r.contains("runner-up")),
            "{reasons:?}"
        );
        let clear = vec![valued(1, true), valued(5, false)];
        assert_eq!(
            assess(&click(1), &page(), None, &clear, Some(0), &guarded()),
            GateVerdict::Execute
        );
    }

    #[test]
    fn without_values_guarded_and_manual_ask_and_auto_acts() {
        let why = "world model unavailable";
        let v = unvalued(&click(1), GateVerdict::Execute, why, &guarded());
        assert_eq!(
            v,
            GateVerdict::Ask {
                reasons: vec![why.into()]
            }
        );
        let manual = GateRules {
            autonomy: Autonomy::Manual,
            ..guarded()
        };
        let asked = GateVerdict::Ask {
            reasons: vec!["manual autonomy asks before every action".into()],
        };
        let GateVerdict::Ask { reasons } = unvalued(&click(1), asked, why, &manual) else {
            panic!()
        };
        assert_eq!(reasons[0], why, "the reason comes first");
        let auto = GateRules {
            autonomy: Autonomy::Auto,
            ..guarded()
        };
        assert_eq!(
            unvalued(&click(1), GateVerdict::Execute, why, &auto),
            GateVerdict::Execute
        );
        let refused = GateVerdict::Refuse { reason: "x".into() };
        assert_eq!(
            unvalued(&click(1), refused.clone(), why, &guarded()),
            refused
        );
    }
}
