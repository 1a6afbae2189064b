//! Whether the caller of a long computation still wants its answer.
//!
//! The service runs vision work on its own CPU threads; when the request behind a job ends
//! (its deadline passed, its client hung up), nobody reads the answer, and a job that ran on
//! regardless would keep a worker, and every request queued behind it, for nothing. Long
//! computations check a [`Cancel`] between their natural units (steps, angles, pyramid levels,
//! row bands) and give up with [`VisionError::Cancelled`]. One OpenCV call is not interrupted:
//! what bounds it is the cost check before the work starts (`inspect::cost`).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::VisionError;

/// A flag shared between the one who may cancel and the computation that checks it. Cloning
/// shares the flag; [`Cancel::never`] has none and costs nothing to check.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Option<Arc<AtomicBool>>);

impl Cancel {
    /// A flag that is not set yet.
    pub fn new() -> Self {
        Self(Some(Arc::new(AtomicBool::new(false))))
    }

    /// For callers that always wait for the answer (tests, benches, the simulator).
    pub const fn never() -> Self {
        Self(None)
    }

    /// Sets the flag: the computation stops at its next check.
    pub fn cancel(&self) {
        if let Some(flag) = &self.0 {
            flag.store(true, Ordering::Relaxed);
        }
    }

    pub fn is_cancelled(&self) -> bool {
        self.0
            .as_ref()
            .is_some_and(|flag| flag.load(Ordering::Relaxed))
    }

    /// `Err(Cancelled)` once the flag is set: the `?` at a computation's checkpoints.
    pub fn check(&self) -> Result<(), VisionError> {
        if self.is_cancelled() {
            Err(VisionError::Cancelled)
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clone_sees_the_cancel_and_never_is_never_cancelled() {
        let cancel = Cancel::new();
        let seen = cancel.clone();
        assert!(seen.check().is_ok());
        cancel.cancel();
        assert!(matches!(seen.check(), Err(VisionError::Cancelled)));
        let never = Cancel::never();
        never.cancel();
        assert!(never.check().is_ok());
    }
}
