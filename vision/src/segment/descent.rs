//! Local search on the (start, width) landscape of I: the extremum-seeking step of the closed
//! loop. From a warm start (the last frame's optimum, or a minimum of the fixed-width sweep)
//! each iteration moves one edge of the interval by one hue step, or shifts the whole interval,
//! whichever lowers I most, until no move does. Every evaluation is two prefix-sum lookups in
//! [`HueStatistics`], so the search costs microseconds; its value is that it stays on the same
//! object's minimum from frame to frame instead of jumping to another one.

use std::ops::RangeInclusive;

use super::{HUE_STEPS, HueStatistics, uncertainty};

/// Where a local search settled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalOptimum {
    /// The interval [start, start + width].
    pub start: u8,
    pub width: u8,
    pub uncertainty: f64,
    pub segmented: u32,
    /// Moves made from the warm start (0: it was already optimal).
    pub iterations: u32,
}

/// Bounds of a local search.
#[derive(Debug, Clone, PartialEq)]
pub struct DescentLimits {
    /// Widths the interval may take; a single width shifts the interval only (the paper's
    /// fixed-width control). Clipped to the statistics' maximum width.
    pub widths: RangeInclusive<u8>,
    /// An interval segmenting fewer pixels holds no object: the lock is lost.
    pub min_area_px: u32,
    /// Moves before the search gives up and reports where it got to.
    pub max_iterations: u32,
}

/// Searches from `(start, width)` for a local minimum of I. `None` when the warm start holds no
/// object (too few segmented pixels, or no interior pixel): the caller must sweep again.
pub fn descend(
    statistics: &HueStatistics,
    start: u8,
    width: u8,
    limits: &DescentLimits,
) -> Option<LocalOptimum> {
    let lowest_width = (*limits.widths.start()).max(1);
    let highest_width = (*limits.widths.end()).min(statistics.max_width());
    if lowest_width > highest_width {
        return None;
    }
    let width = width.clamp(lowest_width, highest_width);
    let evaluate = |start: u8, width: u8| {
        let segmented = statistics.segmented(start, width);
        if segmented < limits.min_area_px {
            return None;
        }
        uncertainty(segmented, statistics.interior(start, width)).map(|value| (value, segmented))
    };
    let (mut best, mut segmented) = evaluate(start, width)?;
    let (mut start, mut width) = (start, width);
    let mut iterations = 0;
    while iterations < limits.max_iterations {
        let mut step = None;
        for (candidate_start, candidate_width) in neighbours(start, width) {
            if !(lowest_width..=highest_width).contains(&candidate_width) {
                continue;
            }
            if let Some((value, area)) = evaluate(candidate_start, candidate_width)
                && value < best
            {
                best = value;
                segmented = area;
                step = Some((candidate_start, candidate_width));
            }
        }
        let Some((next_start, next_width)) = step else {
            break;
        };
        start = next_start;
        width = next_width;
        iterations += 1;
    }
    Some(LocalOptimum {
        start,
        width,
        uncertainty: best,
        segmented,
        iterations,
    })
}

/// The six one-step moves: shift down or up, move the upper edge out or in, move the lower edge
/// out or in. Widths may fall out of range; the caller filters them.
fn neighbours(start: u8, width: u8) -> [(u8, u8); 6] {
    let down = ((usize::from(start) + HUE_STEPS - 1) % HUE_STEPS) as u8;
    let up = ((usize::from(start) + 1) % HUE_STEPS) as u8;
    [
        (down, width),
        (up, width),
        (start, width.saturating_add(1)),
        (start, width.saturating_sub(1)),
        (down, width.saturating_add(1)),
        (up, width.saturating_sub(1)),
    ]
}
