//! Judging one executed step: each distinct prediction the executed
//! candidate's trajectories made for it, against the real change. The
//! result is self-contained (the action, the site, whether the planner
//! valued the action best), so a scorecard needs nothing else.

use serde::{Deserialize, Serialize};

use super::Judge;
use super::claims::{Claim, ClaimsQuestion, Label, actual_changes};
use crate::domain::diff::ObservationDiff;
use crate::domain::{Action, Observation};
use crate::llm::Png;
use crate::planner::CallRecord;

/// One distinct prediction and how it fared.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PredictionVerdict {
    /// The trajectories (0-based) that predicted this change word for word.
    pub trajectories: Vec<usize>,
    pub prediction: String,
    pub claims: Vec<Claim>,
    /// The real changes it did not mention, as the judge saw them.
    #[serde(default)]
    pub missed: Vec<String>,
    /// How many real changes the judge was shown (recall's denominator).
    pub changes: usize,
    /// Why this prediction has no judgement (a failed call, an unreadable
    /// answer); its claims then count for nothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl PredictionVerdict {
    pub fn count(&self, label: Label) -> usize {
        self.claims.iter().filter(|c| c.label == label).count()
    }

    /// The trajectories that predicted it as people count them: `#1 #3`.
    pub fn numbered(&self) -> String {
        self.trajectories
            .iter()
            .map(|i| format!("#{}", i + 1))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// The judge's reading of one executed step, as the journal keeps it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StepJudgement {
    pub step: u32,
    /// The judge's model, described (`offline` for the lexical one).
    pub judge: String,
    /// Whether lexical rules decided rather than a model.
    pub lexical: bool,
    /// The world model whose predictions were judged.
    pub world_model: String,
    /// The predictions were made again after the run (`replay --resimulate
    /// --judge`), not by the run itself.
    #[serde(default)]
    pub resimulated: bool,
    /// The executed action.
    pub action: Action,
    /// The page the action was executed on.
    pub url: String,
    /// Whether the executed action was the candidate the planner valued
    /// best (`None`: nothing was valued, e.g. a person's own action).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_valued: Option<bool>,
    pub predictions: Vec<PredictionVerdict>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub calls: Vec<CallRecord>,
}

impl StepJudgement {
    pub fn count(&self, label: Label) -> usize {
        self.predictions.iter().map(|p| p.count(label)).sum()
    }

    /// Whether any judged claim was contradicted.
    pub fn contradicted(&self) -> bool {
        self.count(Label::Contradicted) > 0
    }

    /// Whether any prediction got a judgement.
    pub fn judged(&self) -> bool {
        self.predictions.iter().any(|p| p.error.is_none())
    }
}

/// Everything the judge is shown about one executed step.
#[derive(Debug, Clone)]
pub struct StepEvidence<'a> {
    pub step: u32,
    pub action: &'a Action,
    /// The action in its described form (`click [12] where [12] is ...`).
    pub described: String,
    pub before: &'a Observation,
    pub after: &'a Observation,
    /// The change each trajectory predicted first, in trajectory order.
    pub predicted: &'a [String],
    pub actual: &'a ObservationDiff,
    pub before_shot: Option<Png>,
    pub after_shot: Option<Png>,
    pub best_valued: Option<bool>,
}

/// Who judges, and whose predictions.
#[derive(Debug, Clone, Default)]
pub struct JudgeNames {
    pub judge: String,
    pub world_model: String,
    pub resimulated: bool,
}

/// The distinct non-empty predictions, each with the trajectories that made it.
fn distinct(predicted: &[String]) -> Vec<(String, Vec<usize>)> {
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, p) in predicted.iter().enumerate() {
        let p = p.trim();
        if p.is_empty() {
            continue;
        }
        match out.iter_mut().find(|(q, _)| q == p) {
            Some((_, ts)) => ts.push(i),
            None => out.push((p.to_string(), vec![i])),
        }
    }
    out
}

/// Asks the judge about each distinct prediction (at once: they are
/// independent). A failed or unreadable answer is kept as that prediction's
/// error; the others stand.
pub async fn judge_step(
    judge: &dyn Judge,
    names: &JudgeNames,
    ev: &StepEvidence<'_>,
) -> StepJudgement {
    let changes = actual_changes(ev.actual);
    let groups = distinct(ev.predicted);
    let asks = groups.iter().map(|(prediction, _)| {
        let q = ClaimsQuestion {
            action: &ev.described,
            before: ev.before,
            after: ev.after,
            prediction,
            actual: ev.actual,
            before_shot: ev.before_shot.as_ref(),
            after_shot: ev.after_shot.as_ref(),
        };
        async move { judge.claims(&q).await }
    });
    let answers = futures::future::join_all(asks).await;
    let mut out = StepJudgement {
        step: ev.step,
        judge: names.judge.clone(),
        lexical: false,
        world_model: names.world_model.clone(),
        resimulated: names.resimulated,
        action: ev.action.clone(),
        url: ev.before.url.clone(),
        best_valued: ev.best_valued,
        predictions: Vec::new(),
        calls: Vec::new(),
    };
    let mut lexical = !groups.is_empty();
    for ((prediction, trajectories), answer) in groups.into_iter().zip(answers) {
        let mut verdict = PredictionVerdict {
            trajectories,
            prediction,
            claims: Vec::new(),
            missed: Vec::new(),
            changes: changes.len(),
            error: None,
        };
        match answer {
            Ok(a) => {
                lexical &= a.lexical;
                out.calls.extend(a.calls);
                match a.unreadable {
                    // Claims read before the unreadable part would count as
                    // if the judge had finished: none count.
                    Some(why) => verdict.error = Some(format!("the judge's answer: {why}")),
                    None => {
                        verdict.claims = a.claims;
                        verdict.missed = a
                            .missed
                            .iter()
                            .filter_map(|&i| changes.get(i).cloned())
                            .collect();
                    }
                }
            }
            Err(e) => {
                lexical = false;
                out.calls.extend(e.call().cloned());
                verdict.error = Some(e.to_string());
            }
        }
        out.predictions.push(verdict);
    }
    out.lexical = lexical;
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectories_are_numbered_from_one_for_people() {
        let p = PredictionVerdict {
            trajectories: vec![0, 2],
            prediction: "A list appears".into(),
            claims: vec![],
            missed: vec![],
            changes: 0,
            error: None,
        };
        assert_eq!(p.numbered(), "#1 #3");
    }

    #[test]
    fn identical_predictions_are_judged_once_with_their_trajectories() {
        let p = vec![
            "A list appears".to_string(),
            " ".into(),
            "A list appears ".into(),
            "Nothing".into(),
        ];
        assert_eq!(
            distinct(&p),
            [
                ("A list appears".to_string(), vec![0, 2]),
                ("Nothing".to_string(), vec![3])
            ]
        );
    }

    #[tokio::test]
    async fn the_offline_judge_judges_a_step_and_says_it_is_lexical() {
        use crate::domain::ElementId;
        use crate::domain::diff::diff;
        let (before, after) = crate::judge::lexical::hats_pages();
        let actual = diff(&before, &after);
        let action = Action::Click { id: ElementId(1) };
        let predicted = vec!["A \"Straw hat\" link appears".to_string(); 2];
        let ev = StepEvidence {
            step: 3,
            action: &action,
            described: "click [1]".into(),
            before: &before,
            after: &after,
            predicted: &predicted,
            actual: &actual,
            before_shot: None,
            after_shot: None,
            best_valued: Some(true),
        };
        let names = JudgeNames {
            judge: "offline".into(),
            world_model: "wm".into(),
            resimulated: false,
        };
        let j = judge_step(&super::super::LexicalJudge, &names, &ev).await;
        assert!(j.lexical && j.judged() && !j.contradicted());
        assert_eq!(j.predictions.len(), 1);
        assert_eq!(j.predictions[0].trajectories, [0, 1]);
        assert_eq!(j.count(Label::Supported), 1);
        assert_eq!((j.step, j.url.as_str()), (3, "http://shop/"));
    }
}
