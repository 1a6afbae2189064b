//! Assembly inspection (the headlamp workcell): finding a part's template near its expected
//! place ([`locate`]), preprocessing the located region ([`preprocess`]) and the checks on it
//! ([`checks`]), and tasks made of those steps ([`task`]).

pub mod checks;
pub mod locate;
pub mod preprocess;
pub mod task;

pub use checks::{CheckOutcome, Fixture};
pub use locate::{LocateParams, Location, MatchMethod, RotationSearch, locate};
pub use preprocess::{Clahe, Preprocess, preprocess};
pub use task::{PassRule, Step, StepKind, StepResult, Task, TaskResult, Template, Violation, run};
