//! The benchmark: task suites over the sandbox sites and the evaluators that judge a run.
//!
//! Pure core: loading a suite reads files, but judging an [`Outcome`] is a pure function.
//! `selfcheck` is an adapter: it runs a task's scripted solution over HTTP to prove
//! the task and its evaluator right. [`runner`] runs agents on a suite's tasks (browsers,
//! sessions, models) and is the adapter the command line drives.

pub mod check;
pub mod evaluate;
pub mod mind2web;
pub mod miniwob;
pub mod report;
pub mod runner;
pub mod selfcheck;
pub mod spec;
pub mod suite;
pub mod webarena;

pub use check::{Refusal, SuiteCheck};
pub use evaluate::{Evaluator, OrderItem, Outcome, StateCheck, Verdict, VoteTarget, evaluate};
pub use selfcheck::{HttpVisitor, SelfCheckError, self_check};
pub use spec::{SpecError, SuiteKind, SuiteSpec};
pub use suite::{HttpStep, Solution, Suite, SuiteError, Task, TaskKind};
