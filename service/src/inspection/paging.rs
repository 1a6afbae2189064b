//! Pages of kept results (the history's and the archive's), newest first: one default size,
//! one ceiling, and ids as the store keeps them.

use crate::error::ServiceError;

/// Results per page when the request does not say.
const DEFAULT_LIMIT: u32 = 50;
/// Most results per page.
pub(super) const MAX_LIMIT: u32 = 1_000;

/// The page size a request asks for (0: the default); refused over the ceiling.
pub(super) fn limit(requested: u32) -> Result<u32, ServiceError> {
    match requested {
        0 => Ok(DEFAULT_LIMIT),
        1..=MAX_LIMIT => Ok(requested),
        _ => Err(ServiceError::invalid(
            "limit",
            format!("{requested} is more than {MAX_LIMIT}; page with before_id"),
        )),
    }
}

/// An API id as the store's row id (ids past SQLite's range match nothing).
pub(super) fn row_id(id: u64) -> i64 {
    i64::try_from(id).unwrap_or(i64::MAX)
}
