//! Planning by simulation (see ARCHITECTURE.md): the roles, the step, the baselines,
//! the risk gate and the run loop's termination rules.

pub mod decide;
pub mod event;
pub mod gate;
pub mod llm_roles;
pub mod offline;
pub mod parse;
pub mod prompts;
pub mod remote_decider;
pub mod report;
pub mod resample;
pub mod roles;
pub mod run;
pub mod step;
pub mod tree;
pub mod watch;

pub use event::{Emitter, RunReport, StepEvent};
pub use roles::{
    CallRecord, Proposal, Refinement, RoleDescriptions, RoleError, Roles, StepContext,
};
pub use step::{PlanError, PlanEvent, PlannerKind, Settings, StepPlan, expand_depth, plan_step};
