//! Assembly inspection (the headlamp workcell): finding a part's template near its expected
//! place ([`locate`]), preprocessing the located region ([`preprocess`]) and the checks on it
//! ([`checks`]).

pub mod checks;
pub mod locate;
pub mod preprocess;

pub use checks::{CheckOutcome, Fixture};
pub use locate::{LocateParams, Location, MatchMethod, RotationSearch, locate};
pub use preprocess::{Clahe, Preprocess, preprocess};

#[cfg(test)]
mod headlamp_tests;
#[cfg(test)]
mod tests;
