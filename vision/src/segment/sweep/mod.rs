//! The fast, exact uncertainty sweep: every increment and every width up to a maximum from
//! one pass over the ROI.
//!
//! A pixel is interior at increment i exactly when the 9 hues of its 3x3 neighbourhood (all
//! chromatic, all inside the ROI) lie in the interval [i, i+w]. Sort those hues around the
//! circle; each gap between circularly consecutive hues leaves a covering arc that starts at
//! the hue after the gap (a) and has length L = 180 - gap. The interval contains the
//! neighbourhood via that arc exactly for i in [a - (w - L), a], and the ranges of different
//! arcs are disjoint. So a histogram H[L][a] over all pixels' arcs gives every interior count:
//! interior(i, w) = sum over L <= w, d in 0..=w-L of H[L][i + d].
//!
//! For widths below 90 only the shortest arc can fit (two arcs of length <= w < 90 would need
//! gaps summing to more than 180), and it is found from the 3x3 minimum and maximum of hue,
//! taken once as is and once with hue shifted by 90 for neighbourhoods that straddle 0. Wider
//! intervals enumerate each pixel's arcs directly.

use opencv::core::{Mat, Rect};
use opencv::prelude::*;

use super::{
    ChromaThresholds, HUE_STEPS, HuePlane, MAX_WIDTH, for_each_hsv_band, hue_plane, uncertainty,
};
use crate::{Cancel, VisionError};

mod all_arcs;
mod rows;
mod shortest_arcs;

use all_arcs::count_all_arcs;
use rows::Row;
use shortest_arcs::{ArcCounter, count_band};

/// Below this maximum width the min/max shortcut is exact (see the module docs).
const SHORTCUT_WIDTH_LIMIT: u8 = 90;

/// A thread of the banded sweep gets at least this many rows: below it, starting the thread
/// costs about what it saves.
const MIN_BAND_ROWS: usize = 64;

/// Counts at one increment of a sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    pub increment: u8,
    pub segmented: u32,
    pub interior: u32,
    /// I = -log2(interior / segmented); `None` when the increment holds no object.
    pub uncertainty: Option<f64>,
}

/// I(i) for all 180 increments at one width.
#[derive(Debug, Clone, PartialEq)]
pub struct UncertaintyCurve {
    pub width: u8,
    pub points: Vec<CurvePoint>,
}

/// The histograms from which every (increment, width) count follows.
#[derive(Debug, Clone)]
pub struct HueStatistics {
    max_width: u8,
    /// Chromatic pixels per hue.
    hue_histogram: [u32; HUE_STEPS],
    /// Prefix sums of `hue_histogram` over two turns, for circular window sums.
    hue_prefix: Vec<u32>,
    /// Per arc length L (0..=max_width): prefix sums over two turns of the arc-start histogram.
    arc_prefix: Vec<Vec<u32>>,
}

fn prefix_over_two_turns(histogram: &[u32; HUE_STEPS]) -> Vec<u32> {
    let mut prefix = Vec::with_capacity(2 * HUE_STEPS + 1);
    prefix.push(0);
    let mut total = 0u32;
    for index in 0..2 * HUE_STEPS {
        total += histogram[index % HUE_STEPS];
        prefix.push(total);
    }
    prefix
}

/// Sum of `histogram[start..start + length]` (circular) from its two-turn prefix sums.
fn circular_window(prefix: &[u32], start: usize, length: usize) -> u32 {
    prefix[start + length] - prefix[start]
}

impl HueStatistics {
    /// Colour conversion of the ROI and one pass over it: counts for every increment and every
    /// width up to `max_width`. The way requests use it.
    pub fn from_image(
        image: &Mat,
        roi: Rect,
        thresholds: ChromaThresholds,
        max_width: u8,
        cancel: &Cancel,
    ) -> Result<Self, VisionError> {
        // As many bands as OpenCV may use threads (one in rovisd, `server.opencv_threads`):
        // a caller that lets one conversion spread over the cores gets the sweep spread too.
        // (OpenCV's `setNumThreads(0)` runs it sequentially but reports its default count
        // here; one thread is asked for with 1.)
        let threads = opencv::core::get_num_threads()?.max(1) as usize;
        let bands = threads.min((roi.height.max(0) as usize / MIN_BAND_ROWS).max(1));
        Self::from_image_in_bands(image, roi, thresholds, max_width, bands, cancel)
    }

    /// [`Self::from_image`] with the ROI's rows cut into `bands` bands, each counted on a
    /// thread of its own (one band: on the caller's thread). The counts add up: a band also
    /// sees the row above and below it, for the 3x3 neighbourhoods of its own edge rows, but
    /// counts neither their hues nor their arcs.
    pub(crate) fn from_image_in_bands(
        image: &Mat,
        roi: Rect,
        thresholds: ChromaThresholds,
        max_width: u8,
        bands: usize,
        cancel: &Cancel,
    ) -> Result<Self, VisionError> {
        check_width(max_width)?;
        if max_width >= SHORTCUT_WIDTH_LIMIT {
            return Self::from_plane(&hue_plane(image, roi, thresholds)?, max_width);
        }
        let rows = roi.height.max(0) as usize;
        let bands = bands.clamp(1, rows.max(1));
        let band = |index: usize| {
            let (first, end) = (rows * index / bands, rows * (index + 1) / bands);
            count_band(image, roi, first..end, thresholds, max_width, cancel)
        };
        if bands == 1 {
            return Ok(band(0)?.finish());
        }
        let counters = std::thread::scope(|scope| {
            let counting: Vec<_> = (1..bands)
                .map(|index| scope.spawn(move || band(index)))
                .collect();
            let mut counters = vec![band(0)];
            // A band that panicked panics the caller, as one band on its own thread would.
            counters.extend(counting.into_iter().map(|thread| {
                thread
                    .join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            }));
            counters.into_iter().collect::<Result<Vec<_>, _>>()
        })?;
        Ok(ArcCounter::combined(max_width, counters))
    }

    /// The same from a hue plane (any width; widths from 90 on enumerate every arc).
    pub fn from_plane(plane: &HuePlane, max_width: u8) -> Result<Self, VisionError> {
        check_width(max_width)?;
        let columns = plane.hue.cols().max(0) as usize;
        let hue = plane.hue.data_bytes()?;
        let chromatic = plane.chromatic.data_bytes()?;
        if max_width < SHORTCUT_WIDTH_LIMIT {
            let mut counter = ArcCounter::new(columns, max_width);
            for (hue, chromatic) in hue
                .chunks_exact(columns.max(1))
                .zip(chromatic.chunks_exact(columns.max(1)))
            {
                counter.push(Row::Plane { hue, chromatic }, true);
            }
            return Ok(counter.finish());
        }
        let mut hue_histogram = [0u32; HUE_STEPS];
        for (value, mask) in hue.iter().zip(chromatic) {
            if *mask != 0 {
                hue_histogram[usize::from(*value) % HUE_STEPS] += 1;
            }
        }
        let mut arcs = vec![[0u32; HUE_STEPS]; usize::from(max_width) + 1];
        count_all_arcs(plane, max_width, &mut arcs)?;
        Ok(Self::from_histograms(max_width, hue_histogram, &arcs))
    }

    fn from_histograms(
        max_width: u8,
        hue_histogram: [u32; HUE_STEPS],
        arcs: &[[u32; HUE_STEPS]],
    ) -> Self {
        Self {
            max_width,
            hue_prefix: prefix_over_two_turns(&hue_histogram),
            hue_histogram,
            arc_prefix: arcs.iter().map(prefix_over_two_turns).collect(),
        }
    }

    pub fn max_width(&self) -> u8 {
        self.max_width
    }

    /// Chromatic pixels per hue.
    pub fn hue_histogram(&self) -> &[u32; HUE_STEPS] {
        &self.hue_histogram
    }

    /// Segmented pixels at increment `increment` and width `width`.
    pub fn segmented(&self, increment: u8, width: u8) -> u32 {
        circular_window(
            &self.hue_prefix,
            usize::from(increment) % HUE_STEPS,
            usize::from(width) + 1,
        )
    }

    /// Interior pixels at increment `increment` and width `width` (`width <= max_width`).
    pub fn interior(&self, increment: u8, width: u8) -> u32 {
        let start = usize::from(increment) % HUE_STEPS;
        (0..=usize::from(width.min(self.max_width)))
            .map(|length| {
                circular_window(
                    &self.arc_prefix[length],
                    start,
                    usize::from(width) - length + 1,
                )
            })
            .sum()
    }

    /// The uncertainty curve at `width` (1..=max_width).
    pub fn curve(&self, width: u8) -> Result<UncertaintyCurve, VisionError> {
        check_width(width)?;
        if width > self.max_width {
            return Err(VisionError::out_of_range(
                "width",
                f64::from(width),
                format!("1 to {} for these statistics", self.max_width),
            ));
        }
        let points = (0..HUE_STEPS as u8)
            .map(|increment| {
                let segmented = self.segmented(increment, width);
                let interior = self.interior(increment, width);
                CurvePoint {
                    increment,
                    segmented,
                    interior,
                    uncertainty: uncertainty(segmented, interior),
                }
            })
            .collect();
        Ok(UncertaintyCurve { width, points })
    }
}

/// Refuses widths outside 1..=179.
pub fn check_width(width: u8) -> Result<(), VisionError> {
    if (1..=MAX_WIDTH).contains(&width) {
        Ok(())
    } else {
        Err(VisionError::out_of_range(
            "width",
            f64::from(width),
            format!("1 to {MAX_WIDTH} hue steps"),
        ))
    }
}
