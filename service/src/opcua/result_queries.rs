//! OPC 40100's two mandatory ResultManagement methods over the replay archive (and, for one
//! id, the history): GetResultById and GetResultListFiltered, with the spec's argument names
//! and its ResultDataType flattened into arrays as the other methods' results are.

use opcua::types::{StatusCode, Variant, VariantScalarTypeId};

use super::methods::{NO_ERROR, Refusal, booleans, int32, step_arrays, string, strings, uint32};
use crate::state::AppState;

pub(super) async fn get_result_by_id(
    state: &AppState,
    arguments: &[Variant],
) -> Result<Vec<Variant>, Refusal> {
    let text = string(arguments, 0, "ResultId")?;
    let id = text
        .trim()
        .parse::<u64>()
        .map_err(|_| Refusal::argument(0, "ResultId", "a result id in decimal digits"))?;
    // The timeout is a hint for what the server holds; it holds nothing.
    int32(arguments, 1, "Timeout")?;
    let (result, archived) = crate::inspection::find_result(state, id).await?;
    let mut outputs = vec![
        result.task.as_str().into(),
        result.version.into(),
        result.passed.into(),
        result.trigger_label.as_str().into(),
        result.millis.into(),
        archived.into(),
    ];
    outputs.extend(step_arrays(&result.steps));
    outputs.push(NO_ERROR.into());
    Ok(outputs)
}

pub(super) async fn get_result_list_filtered(
    state: &AppState,
    arguments: &[Variant],
) -> Result<Vec<Variant>, Refusal> {
    let passed = match int32(arguments, 0, "ResultState")? {
        0 => None,
        1 => Some(true),
        2 => Some(false),
        _ => {
            return Err(Refusal {
                status: StatusCode::BadInvalidArgument,
                argument: Some((0, StatusCode::BadOutOfRange)),
                message: "argument ResultState must be 0 (any), 1 (passed) or 2 (failed)".into(),
            });
        }
    };
    let filter = crate::inspection::ArchiveFilter {
        passed,
        label: string(arguments, 1, "PartId")?,
        task: string(arguments, 2, "InternalRecipeId")?,
        limit: uint32(arguments, 3, "MaxResults")?,
        offset: uint32(arguments, 4, "StartIndex")?,
        before_id: None,
    };
    int32(arguments, 5, "Timeout")?;
    let offset = filter.offset;
    let (results, total) = crate::inspection::filter_archived_results(state, filter).await?;
    let count = results.len() as u32;
    let complete = u64::from(offset) + u64::from(count) >= u64::from(total);
    let ids: Vec<String> = results
        .iter()
        .map(|record| record.result_id.to_string())
        .collect();
    Ok(vec![
        complete.into(),
        count.into(),
        0u32.into(),
        strings(ids.iter().map(String::as_str)),
        strings(results.iter().map(|record| record.task.as_str())),
        Variant::from((
            VariantScalarTypeId::UInt32,
            results
                .iter()
                .map(|record| record.version.into())
                .collect::<Vec<Variant>>(),
        )),
        booleans(results.iter().map(|record| record.passed)),
        Variant::from((
            VariantScalarTypeId::DateTime,
            results
                .iter()
                .map(|record| {
                    let ms = record
                        .inspected_at
                        .as_ref()
                        .map_or(0, |at| at.seconds * 1000 + i64::from(at.nanos) / 1_000_000);
                    Variant::from(opcua_time(ms))
                })
                .collect::<Vec<Variant>>(),
        )),
        NO_ERROR.into(),
    ])
}

/// OPC UA's DateTime counts 100 ns ticks since 1601-01-01; the Unix epoch is this many.
const UNIX_EPOCH_TICKS: i64 = 116_444_736_000_000_000;

/// Milliseconds since the Unix epoch (the store's) as an OPC UA DateTime; the null time for
/// one before the epoch or past the year 30000 (never written by rovisd).
fn opcua_time(ms: i64) -> opcua::types::DateTime {
    const MOST_MS: i64 = 900_000_000_000_000;
    if (0..MOST_MS).contains(&ms) {
        opcua::types::DateTime::from(UNIX_EPOCH_TICKS + ms * 10_000)
    } else {
        opcua::types::DateTime::null()
    }
}
