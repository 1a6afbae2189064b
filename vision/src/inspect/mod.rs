//! Assembly inspection (the headlamp workcell): finding a part's template near its expected
//! place ([`locate`], its score peaks in `peak`), preprocessing the located region ([`preprocess`]) and the checks on it
//! ([`checks`]), and tasks made of those steps ([`task`], the kinds in `steps`, documents read in
//! `document`) with their runner ([`run`]).

pub mod checks;
mod correlate;
pub mod cost;
mod document;
pub mod locate;
mod memo;
pub mod params;
pub(crate) mod peak;
pub mod preprocess;
mod run;
mod steps;
pub mod task;

pub use checks::{CheckOutcome, Fixture};
pub use locate::{LocateParams, Location, MatchMethod, RotationSearch, locate};
pub use params::{KindDescription, Limit, Param, ParamType, Presence};
pub use preprocess::{Clahe, Preprocess, preprocess};
pub use run::{StepResult, TaskResult, run};
pub use steps::*;
pub use task::{ArchiveKeep, ArchivePolicy, PassRule, Step, Task, Template, Violation};
