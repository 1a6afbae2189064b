//! The sweep for widths below 90: each pixel's shortest covering arc from the 3x3 minimum and
//! maximum of hue, streamed a row at a time, a band of rows per thread; on x86-64 with AVX2
//! the row passes are compiled for it as well and chosen at run time.

use opencv::core::{Mat, Rect};

use super::rows::{
    LANES, Row, RowWindow, add_in_lanes, at_least, shift_half_turn, sum_lanes, three_way,
};
use super::{ChromaThresholds, HUE_STEPS, HueStatistics, for_each_hsv_band};
use crate::{Cancel, VisionError};

/// The widths-below-90 sweep as a stream of rows, with three rows of state: the 3x3 minimum
/// and maximum of hue (plain and shifted) are taken separably, and each pixel whose whole
/// neighbourhood is chromatic and inside the ROI adds its shortest covering arc.
///
/// Every per-pixel step is a branch-free pass over a row, so that it vectorises; the only
/// scattered writes are the two histogram increments per pixel, whose bins are computed first.
/// (On a textured, all-chromatic photo a branch per pixel on "is the arc short enough" is
/// mispredicted about as often as not.)
#[derive(Debug)]
pub(super) struct ArcCounter {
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

    pub(super) fn new(columns: usize, max_width: u8) -> Self {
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
    pub(super) fn push(&mut self, row: Row<'_>, count_hues: bool) {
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

    pub(super) fn finish(self) -> HueStatistics {
        Self::combined(self.max_width, [self])
    }

    /// The statistics of counters that each counted a band of one ROI.
    pub(super) fn combined(
        max_width: u8,
        counters: impl IntoIterator<Item = Self>,
    ) -> HueStatistics {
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
pub(super) fn count_band(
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
