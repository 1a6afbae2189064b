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

use opencv::core::{BORDER_CONSTANT, Mat, Point, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;

use super::{
    ChromaThresholds, HUE_STEPS, HuePlane, MAX_WIDTH, for_each_hsv_band, hue_plane, uncertainty,
};
use crate::{Cancel, VisionError};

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

/// 0xFF when `value >= minimum`, else 0. Written as a max so that it vectorises (SSE2 has no
/// unsigned byte comparison, and LLVM leaves `>=` on bytes scalar).
#[inline(always)]
fn at_least(value: u8, minimum: u8) -> u8 {
    0u8.wrapping_sub(u8::from(value.max(minimum) == value))
}

/// Hue shifted by half a turn, so that neighbourhoods straddling 0 become contiguous.
/// Branch-free so that the row loop vectorises.
#[inline(always)]
fn shift_half_turn(hue: u8) -> u8 {
    let wraps = u8::from(hue >= 90);
    hue.wrapping_add(90).wrapping_sub(wraps.wrapping_mul(180))
}

/// `output[k] = combine(input[k], input[k + 1], input[k + 2])`, written over equal-length
/// slices so that the compiler drops bounds checks and vectorises.
#[inline(always)]
fn three_way(output: &mut [u8], input: &[u8], combine: impl Fn(u8, u8) -> u8) {
    let length = output.len();
    let (left, middle, right) = (
        &input[..length],
        &input[1..length + 1],
        &input[2..length + 2],
    );
    for (((out, a), b), c) in output.iter_mut().zip(left).zip(middle).zip(right) {
        *out = combine(combine(*a, *b), *c);
    }
}

/// Row-wise horizontal 3-neighbourhood of one image row: min and max of hue and shifted hue,
/// and whether all three pixels are chromatic (0 at the ROI's left and right edges).
#[derive(Debug, Clone)]
struct RowWindow {
    minimum: Vec<u8>,
    maximum: Vec<u8>,
    shifted_minimum: Vec<u8>,
    shifted_maximum: Vec<u8>,
    valid: Vec<u8>,
}

impl RowWindow {
    fn new(columns: usize) -> Self {
        Self {
            minimum: vec![0; columns],
            maximum: vec![0; columns],
            shifted_minimum: vec![0; columns],
            shifted_maximum: vec![0; columns],
            valid: vec![0; columns],
        }
    }
}

/// One ROI row as the sweep receives it.
#[derive(Debug, Clone, Copy)]
enum Row<'a> {
    /// Interleaved 8-bit HSV pixels, and the thresholds that say which are chromatic.
    Hsv {
        pixels: &'a [u8],
        thresholds: ChromaThresholds,
    },
    /// A hue plane's row and its chromatic mask (non-zero where chromatic).
    Plane { hue: &'a [u8], chromatic: &'a [u8] },
}

/// Interleaved copies of each scatter histogram, summed at the end: consecutive pixels of
/// equal value would otherwise wait on one counter's previous increment.
const LANES: usize = 4;

/// Pixels per block of `add_in_lanes`; a block holding only discards is skipped, which keeps
/// mostly grey ROIs cheap.
const BLOCK: usize = 16;

/// `lanes[k % LANES][bins[k]] += 1` for every k, skipping blocks whose bins are all `discard`
/// (the bin that collects what is not counted; it is never read).
#[inline(always)]
fn add_in_lanes(lanes: &mut [Vec<u32>; LANES], bins: &[u16], discard: u16) {
    let mut blocks = bins.chunks_exact(BLOCK);
    for block in blocks.by_ref() {
        // An `|` fold vectorises; `all` stops early and so compares one bin at a time.
        if block.iter().fold(0, |any, bin| any | (bin ^ discard)) == 0 {
            continue;
        }
        for group in block.chunks_exact(LANES) {
            for (lane, bin) in lanes.iter_mut().zip(group) {
                lane[usize::from(*bin)] += 1;
            }
        }
    }
    for (index, bin) in blocks.remainder().iter().enumerate() {
        lanes[index % LANES][usize::from(*bin)] += 1;
    }
}

/// Copies of one histogram (the lanes of one counter or of several) added up.
fn sum_lanes(lanes: impl IntoIterator<Item = Vec<u32>>) -> Vec<u32> {
    let mut lanes = lanes.into_iter();
    let mut total = lanes.next().unwrap_or_default();
    for lane in lanes {
        for (total, count) in total.iter_mut().zip(lane) {
            *total += count;
        }
    }
    total
}

/// The widths-below-90 sweep as a stream of rows, with three rows of state: the 3x3 minimum
/// and maximum of hue (plain and shifted) are taken separably, and each pixel whose whole
/// neighbourhood is chromatic and inside the ROI adds its shortest covering arc.
///
/// Every per-pixel step is a branch-free pass over a row, so that it vectorises; the only
/// scattered writes are the two histogram increments per pixel, whose bins are computed first.
/// (On a textured, all-chromatic photo a branch per pixel on "is the arc short enough" is
/// mispredicted about as often as not.)
#[derive(Debug)]
struct ArcCounter {
    columns: usize,
    max_width: u8,
    /// The row being added: its hue and chromatic mask (0xFF or 0).
    row_hue: Vec<u8>,
    row_chromatic: Vec<u8>,
    shifted: Vec<u8>,
    windows: [RowWindow; 3],
    /// The 3x3 results of the middle row.
    vertical: RowWindow,
    /// Per column, the histogram bin its pixel adds to (hue, or the middle row's arc).
    bins: Vec<u16>,
    rows_seen: usize,
    /// Chromatic pixels per hue value (0..=255), bin 256 the discard.
    hue_histogram: [Vec<u32>; LANES],
    /// Arc histograms H[L][a] at L * 180 + a; the row after the last length is the discard.
    arcs: [Vec<u32>; LANES],
}

impl ArcCounter {
    const HUE_DISCARD: u16 = 256;

    fn new(columns: usize, max_width: u8) -> Self {
        let arc_bins = (usize::from(max_width) + 2) * HUE_STEPS;
        Self {
            columns,
            max_width,
            row_hue: vec![0; columns],
            row_chromatic: vec![0; columns],
            shifted: vec![0; columns],
            windows: [
                RowWindow::new(columns),
                RowWindow::new(columns),
                RowWindow::new(columns),
            ],
            vertical: RowWindow::new(columns),
            bins: vec![0; columns],
            rows_seen: 0,
            hue_histogram: std::array::from_fn(|_| vec![0; usize::from(Self::HUE_DISCARD) + 1]),
            arcs: std::array::from_fn(|_| vec![0; arc_bins]),
        }
    }

    fn arc_discard(&self) -> u16 {
        (u16::from(self.max_width) + 1) * HUE_STEPS as u16
    }

    /// Adds one row.
    ///
    /// The row passes are the same code either way; on a CPU with AVX2 they are compiled for
    /// it as well and chosen at run time, since the release build targets baseline x86-64
    /// (SSE2) so that it runs on every machine. AVX2 matters most for taking interleaved HSV
    /// apart, which SSE2 code does a byte at a time.
    fn push(&mut self, row: Row<'_>, count_hues: bool) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            #[allow(
                unsafe_code,
                reason = "calling a function compiled for AVX2 needs unsafe; the CPU was checked"
            )]
            // SAFETY: `push_avx2` requires only AVX2, which this CPU has (checked above).
            unsafe {
                self.push_avx2(row, count_hues);
            }
            return;
        }
        self.push_portable(row, count_hues);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn push_avx2(&mut self, row: Row<'_>, count_hues: bool) {
        self.push_portable(row, count_hues);
    }

    /// Inlined into both of `push`'s versions, with everything it calls.
    #[inline(always)]
    fn push_portable(&mut self, row: Row<'_>, count_hues: bool) {
        let (mut hue, mut chromatic) = (
            std::mem::take(&mut self.row_hue),
            std::mem::take(&mut self.row_chromatic),
        );
        match row {
            Row::Hsv { pixels, thresholds } => {
                for ((pixel, hue), chromatic) in
                    pixels.chunks_exact(3).zip(&mut hue).zip(&mut chromatic)
                {
                    *hue = pixel[0];
                    *chromatic =
                        at_least(pixel[1], thresholds.s_min) & at_least(pixel[2], thresholds.v_min);
                }
            }
            Row::Plane {
                hue: plane_hue,
                chromatic: mask,
            } => {
                hue.copy_from_slice(plane_hue);
                for (chromatic, mask) in chromatic.iter_mut().zip(mask) {
                    *chromatic = 0u8.wrapping_sub(u8::from(*mask != 0));
                }
            }
        }
        self.add_row(&hue, &chromatic, count_hues);
        (self.row_hue, self.row_chromatic) = (hue, chromatic);
    }

    /// Adds one row: `hue` in 0..179, `chromatic` 0xFF for chromatic pixels, 0 otherwise.
    /// Without `count_hues` the row only neighbours the rows counted (a band's edge).
    #[inline(always)]
    fn add_row(&mut self, hue: &[u8], chromatic: &[u8], count_hues: bool) {
        let columns = self.columns;
        // The oldest window becomes the newest row's.
        self.windows.rotate_left(1);
        self.rows_seen += 1;
        let window = &mut self.windows[2];
        window.valid.fill(0);
        let any_chromatic = chromatic.iter().fold(0, |any, mask| any | mask) != 0;
        if any_chromatic {
            for ((bin, value), mask) in self.bins.iter_mut().zip(hue).zip(chromatic) {
                // Branch-free `if chromatic { value } else { HUE_DISCARD }`.
                *bin = u16::from(value & mask) | (u16::from(!mask & 1) << 8);
            }
            if count_hues {
                add_in_lanes(&mut self.hue_histogram, &self.bins, Self::HUE_DISCARD);
            }
            for (shifted, value) in self.shifted.iter_mut().zip(hue) {
                *shifted = shift_half_turn(*value);
            }
        }
        if any_chromatic && columns >= 3 {
            let inner = 1..columns - 1;
            three_way(&mut window.minimum[inner.clone()], hue, u8::min);
            three_way(&mut window.maximum[inner.clone()], hue, u8::max);
            three_way(
                &mut window.shifted_minimum[inner.clone()],
                &self.shifted,
                u8::min,
            );
            three_way(
                &mut window.shifted_maximum[inner.clone()],
                &self.shifted,
                u8::max,
            );
            three_way(&mut window.valid[inner], chromatic, |a, b| a & b);
        }
        if self.rows_seen >= 3 {
            self.count_middle_row();
        }
    }

    /// Counts the arcs of the middle one of the three rows held.
    #[inline(always)]
    fn count_middle_row(&mut self) {
        let [above, middle, below] = &self.windows;
        let columns = self.columns;
        let vertical =
            |output: &mut Vec<u8>, pick: fn(&RowWindow) -> &Vec<u8>, combine: fn(u8, u8) -> u8| {
                let (a, b, c) = (
                    &pick(above)[..columns],
                    &pick(middle)[..columns],
                    &pick(below)[..columns],
                );
                for (((out, a), b), c) in output[..columns].iter_mut().zip(a).zip(b).zip(c) {
                    *out = combine(combine(*a, *b), *c);
                }
            };
        let (max_width, discard) = (self.max_width, self.arc_discard());
        let buffers = &mut self.vertical;
        vertical(&mut buffers.valid, |window| &window.valid, |a, b| a & b);
        if buffers.valid.iter().fold(0, |any, ok| any | ok) == 0 {
            return;
        }
        vertical(&mut buffers.minimum, |window| &window.minimum, u8::min);
        vertical(&mut buffers.maximum, |window| &window.maximum, u8::max);
        vertical(
            &mut buffers.shifted_minimum,
            |window| &window.shifted_minimum,
            u8::min,
        );
        vertical(
            &mut buffers.shifted_maximum,
            |window| &window.shifted_maximum,
            u8::max,
        );
        fn columns_of(values: &[u8], columns: usize) -> &[u8] {
            &values[..columns]
        }
        for (((((bin, valid), minimum), maximum), shifted_minimum), shifted_maximum) in self.bins
            [..columns]
            .iter_mut()
            .zip(columns_of(&buffers.valid, columns))
            .zip(columns_of(&buffers.minimum, columns))
            .zip(columns_of(&buffers.maximum, columns))
            .zip(columns_of(&buffers.shifted_minimum, columns))
            .zip(columns_of(&buffers.shifted_maximum, columns))
        {
            let plain_length = maximum - minimum;
            let shifted_length = shifted_maximum - shifted_minimum;
            let plain = plain_length <= max_width;
            // Shifting by half a turn is its own inverse.
            let (length, start) = if plain {
                (plain_length, *minimum)
            } else {
                (shifted_length, shift_half_turn(*shifted_minimum))
            };
            let fits = *valid != 0 && (plain || shifted_length <= max_width);
            *bin = if fits {
                u16::from(length) * HUE_STEPS as u16 + u16::from(start)
            } else {
                discard
            };
        }
        add_in_lanes(&mut self.arcs, &self.bins[..columns], discard);
    }

    fn finish(self) -> HueStatistics {
        Self::combined(self.max_width, [self])
    }

    /// The statistics of counters that each counted a band of one ROI.
    fn combined(max_width: u8, counters: impl IntoIterator<Item = Self>) -> HueStatistics {
        // Every lane of every band is one more copy of the histogram to add.
        let (hue_lanes, arc_lanes): (Vec<_>, Vec<_>) = counters
            .into_iter()
            .map(|counter| (counter.hue_histogram, counter.arcs))
            .unzip();
        let counts = sum_lanes(hue_lanes.into_iter().flatten());
        let arc_counts = sum_lanes(arc_lanes.into_iter().flatten());
        let mut hue_histogram = [0u32; HUE_STEPS];
        for (value, count) in counts[..usize::from(Self::HUE_DISCARD)].iter().enumerate() {
            hue_histogram[value % HUE_STEPS] += count;
        }
        let arcs: Vec<[u32; HUE_STEPS]> = arc_counts
            .chunks_exact(HUE_STEPS)
            .take(usize::from(max_width) + 1)
            .map(|row| std::array::from_fn(|start| row[start]))
            .collect();
        HueStatistics::from_histograms(max_width, hue_histogram, &arcs)
    }
}

/// The counter of the ROI rows `rows` (relative to the ROI), fed the rows beside them too.
fn count_band(
    image: &Mat,
    roi: Rect,
    rows: std::ops::Range<usize>,
    thresholds: ChromaThresholds,
    max_width: u8,
    cancel: &Cancel,
) -> Result<ArcCounter, VisionError> {
    let columns = roi.width.max(0) as usize;
    let mut counter = ArcCounter::new(columns, max_width);
    let first_seen = rows.start.saturating_sub(1);
    let end_seen = (rows.end + 1).min(roi.height.max(0) as usize);
    let seen = Rect::new(
        roi.x,
        roi.y + first_seen as i32,
        roi.width,
        (end_seen - first_seen) as i32,
    );
    let mut row = first_seen;
    for_each_hsv_band(image, seen, |band| {
        cancel.check()?;
        for pixels in band.chunks_exact(3 * columns) {
            counter.push(Row::Hsv { pixels, thresholds }, rows.contains(&row));
            row += 1;
        }
        Ok(())
    })?;
    Ok(counter)
}

/// 3x3 erosion with everything outside the image counting as 0.
fn erode_with_empty_border(mask: &Mat) -> Result<Mat, VisionError> {
    let kernel =
        imgproc::get_structuring_element(imgproc::MORPH_RECT, Size::new(3, 3), Point::new(-1, -1))?;
    let mut eroded = Mat::default();
    imgproc::erode(
        mask,
        &mut eroded,
        &kernel,
        Point::new(-1, -1),
        1,
        BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    Ok(eroded)
}

/// Any width: every covering arc of each eligible pixel's neighbourhood.
fn count_all_arcs(
    plane: &HuePlane,
    max_width: u8,
    arcs: &mut [[u32; HUE_STEPS]],
) -> Result<(), VisionError> {
    let (rows, columns) = (plane.hue.rows() as usize, plane.hue.cols() as usize);
    let hue = plane.hue.data_bytes()?;
    // A pixel can be interior only if it and its 8 neighbours are chromatic and in the ROI.
    let eligible = erode_with_empty_border(&plane.chromatic)?;
    let eligible = eligible.data_bytes()?;
    let mut hues = [0u8; 9];
    for row in 1..rows.saturating_sub(1) {
        for column in 1..columns.saturating_sub(1) {
            if eligible[row * columns + column] == 0 {
                continue;
            }
            let mut count = 0;
            for neighbour_row in row - 1..=row + 1 {
                for neighbour_column in column - 1..=column + 1 {
                    hues[count] = hue[neighbour_row * columns + neighbour_column];
                    count += 1;
                }
            }
            hues.sort_unstable();
            let mut distinct = hues.to_vec();
            distinct.dedup();
            for (index, start) in distinct.iter().enumerate() {
                // The arc starting at `start` runs forward to the hue before it, circularly.
                let end = distinct[(index + distinct.len() - 1) % distinct.len()];
                let length =
                    (i32::from(end) - i32::from(*start)).rem_euclid(HUE_STEPS as i32) as usize;
                if length <= usize::from(max_width) {
                    arcs[length][usize::from(*start)] += 1;
                }
            }
        }
    }
    Ok(())
}
