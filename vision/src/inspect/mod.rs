//! Assembly inspection (the headlamp workcell): finding a part's template near its expected
//! place, then checks on the located region.

pub mod locate;

pub use locate::{LocateParams, Location, MatchMethod, RotationSearch, locate};

#[cfg(test)]
mod tests;
