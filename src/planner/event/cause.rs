//! The typed half of the failure events: which call a `Failed` trajectory
//! lost, and which stage an `Error` notice comes from. The journal keeps
//! both by name, and reads any name it does not know (a journal from
//! before they were kept, or from a later build) as unknown instead of
//! refusing the line.

use serde::{Deserialize, Serialize};

/// Which model call a candidate's or trajectory's failure came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", from = "String")]
pub enum FailureCause {
    /// The world model's prediction of an imagined step.
    Predict,
    /// The imagined policy's next action after an imagined step.
    ImagineNext,
    /// The reward model's scoring of a trajectory.
    Score,
    /// The reward model's direct scoring of a candidate (`rerank`).
    Rerank,
    /// Not said: a journal written before causes were kept, or a name this
    /// build does not know.
    #[default]
    Unknown,
}

impl FailureCause {
    pub const ALL: &'static [FailureCause] = &[
        FailureCause::Predict,
        FailureCause::ImagineNext,
        FailureCause::Score,
        FailureCause::Rerank,
        FailureCause::Unknown,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            FailureCause::Predict => "predict",
            FailureCause::ImagineNext => "imagine_next",
            FailureCause::Score => "score",
            FailureCause::Rerank => "rerank",
            FailureCause::Unknown => "unknown",
        }
    }
}

impl From<String> for FailureCause {
    fn from(name: String) -> FailureCause {
        FailureCause::ALL
            .iter()
            .copied()
            .find(|c| c.as_str() == name)
            .unwrap_or_default()
    }
}

impl std::fmt::Display for FailureCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Where an `Error` notice comes from: a stage of the step that went on
/// without what failed, or a consumer of the events. Written as the names
/// journals have always had; a name this build does not know is kept as it
/// was, so the notice still shows it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(from = "String", into = "String")]
pub enum ErrorStage {
    /// The refiner failed; every candidate was kept.
    Refine,
    /// An imagined action could not be read; its trajectory ended there.
    Imagine,
    /// More reward samples were asked for and the call failed.
    Resimulate,
    /// The session could not mask an event, so it is not shown.
    Mask,
    /// A stage named by a journal this build does not know.
    Other(String),
}

impl ErrorStage {
    pub fn as_str(&self) -> &str {
        match self {
            ErrorStage::Refine => "refine",
            ErrorStage::Imagine => "imagine",
            ErrorStage::Resimulate => "resimulate",
            ErrorStage::Mask => "mask",
            ErrorStage::Other(name) => name,
        }
    }
}

impl From<&str> for ErrorStage {
    fn from(name: &str) -> ErrorStage {
        match name {
            "refine" => ErrorStage::Refine,
            "imagine" => ErrorStage::Imagine,
            "resimulate" => ErrorStage::Resimulate,
            "mask" => ErrorStage::Mask,
            other => ErrorStage::Other(other.to_string()),
        }
    }
}

impl From<String> for ErrorStage {
    fn from(name: String) -> ErrorStage {
        ErrorStage::from(name.as_str())
    }
}

impl From<ErrorStage> for String {
    fn from(stage: ErrorStage) -> String {
        stage.as_str().to_string()
    }
}

impl std::fmt::Display for ErrorStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_failure_cause_reads_back_by_its_name() {
        for &cause in FailureCause::ALL {
            let json = serde_json::to_string(&cause).unwrap();
            assert_eq!(json, format!("\"{cause}\""));
            assert_eq!(serde_json::from_str::<FailureCause>(&json).unwrap(), cause);
        }
    }

    #[test]
    fn a_failure_cause_this_build_does_not_know_reads_as_unknown() {
        let read: FailureCause = serde_json::from_str("\"refine_twice\"").unwrap();
        assert_eq!(read, FailureCause::Unknown);
    }

    #[test]
    fn error_stages_are_written_as_the_names_journals_always_had() {
        for (stage, name) in [
            (ErrorStage::Refine, "refine"),
            (ErrorStage::Imagine, "imagine"),
            (ErrorStage::Resimulate, "resimulate"),
            (ErrorStage::Mask, "mask"),
        ] {
            let json = serde_json::to_string(&stage).unwrap();
            assert_eq!(json, format!("\"{name}\""));
            assert_eq!(serde_json::from_str::<ErrorStage>(&json).unwrap(), stage);
            assert_eq!(stage.to_string(), name);
        }
    }

    #[test]
    fn an_unknown_error_stage_keeps_its_name() {
        let read: ErrorStage = serde_json::from_str("\"observe\"").unwrap();
        assert_eq!(read, ErrorStage::Other("observe".into()));
        assert_eq!(read.to_string(), "observe");
        assert_eq!(serde_json::to_string(&read).unwrap(), "\"observe\"");
    }
}
