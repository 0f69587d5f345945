//! `session.json`: what a session is about, written once when it starts.

use serde::{Deserialize, Serialize};

use crate::domain::UnreadableRewards;
use crate::planner::{PlannerKind, RoleDescriptions, Settings};

/// The journal format this build writes; it reads this one and every one
/// before it. Bump it when a field's meaning changes or a reader of the
/// previous format could misread a file.
///
/// 2: every journal line has the `step` its event belongs to, as the event's
/// emitter stamped it. Format 1 had none: its reader inferred each line's
/// step from the order of the lines.
pub const FORMAT_VERSION: u32 = 2;

/// The oldest journal format this build still reads.
pub const OLDEST_FORMAT: u32 = 1;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionMeta {
    /// [`FORMAT_VERSION`] when written.
    pub format: u32,
    /// The dreamscope version that wrote it.
    pub dreamscope: String,
    /// Start time, RFC 3339 in UTC.
    pub created: String,
    pub task: String,
    pub start_url: String,
    pub settings: SessionSettings,
    pub max_steps: u32,
    /// `manual`, `guarded` or `auto`.
    pub autonomy: String,
    pub models: ModelIds,
    /// True when any role used the offline (lexical) models.
    pub offline: bool,
    /// The browser's product and version, when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub browser: Option<String>,
    /// Free words about the session (how an example was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// The planner settings (the planner, K, S, N, H, the unreadable-rewards rule), as stored.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SessionSettings {
    pub planner: PlannerKind,
    pub candidates: usize,
    pub sims: u32,
    pub samples: u32,
    pub horizon: u32,
    /// Absent in sessions from before the rule existed, which left
    /// unreadable samples out of the mean.
    #[serde(default = "left_out")]
    pub unreadable_rewards: UnreadableRewards,
}

fn left_out() -> UnreadableRewards {
    UnreadableRewards::Skip
}

impl From<Settings> for SessionSettings {
    fn from(s: Settings) -> Self {
        SessionSettings {
            planner: s.planner,
            candidates: s.candidates,
            sims: s.sims,
            samples: s.samples,
            horizon: s.horizon,
            unreadable_rewards: s.unreadable_rewards,
        }
    }
}

impl From<SessionSettings> for Settings {
    fn from(s: SessionSettings) -> Self {
        Settings {
            planner: s.planner,
            candidates: s.candidates,
            sims: s.sims,
            samples: s.samples,
            horizon: s.horizon,
            unreadable_rewards: s.unreadable_rewards,
        }
    }
}

/// The one-line description of each role's model (provider, model, host).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelIds {
    pub policy: String,
    pub refiner: String,
    pub world_model: String,
    pub reward: String,
    /// Sessions recorded before the judge existed have none.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub judge: String,
}

impl From<&RoleDescriptions> for ModelIds {
    fn from(n: &RoleDescriptions) -> Self {
        ModelIds {
            policy: n.policy.clone(),
            refiner: n.refiner.clone(),
            world_model: n.world_model.clone(),
            reward: n.reward.clone(),
            judge: n.judge.clone(),
        }
    }
}

impl From<&ModelIds> for RoleDescriptions {
    fn from(m: &ModelIds) -> Self {
        RoleDescriptions {
            policy: m.policy.clone(),
            refiner: m.refiner.clone(),
            world_model: m.world_model.clone(),
            reward: m.reward.clone(),
            judge: m.judge.clone(),
        }
    }
}

/// RFC 3339 (`2025-01-31T09:05:00Z`) and folder-name (`20250131T090500Z`)
/// forms of a time, in UTC, without a calendar crate.
pub fn utc_stamps(t: std::time::SystemTime) -> (String, String) {
    let secs = t
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let (h, m, s) = (rem / 3600, rem % 3600 / 60, rem % 60);
    // Howard Hinnant's days-to-civil.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let mo = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(mo <= 2);
    (
        format!("{y:04}-{mo:02}-{d:02}T{h:02}:{m:02}:{s:02}Z"),
        format!("{y:04}{mo:02}{d:02}T{h:02}{m:02}{s:02}Z"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_utc_calendar_dates() {
        let t = std::time::UNIX_EPOCH + std::time::Duration::from_secs(1_709_251_199);
        let (rfc, folder) = utc_stamps(t);
        assert_eq!(rfc, "2024-02-29T23:59:59Z");
        assert_eq!(folder, "20240229T235959Z");
    }
}
