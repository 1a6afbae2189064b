//! The row kernels of the shortest-arc sweep: branch-free passes over one row that the
//! compiler vectorises, and the lane-split histograms their bins are scattered into.

use super::ChromaThresholds;

/// 0xFF when `value >= minimum`, else 0. Written as a max so that it vectorises (SSE2 has no
/// unsigned byte comparison, and LLVM leaves `>=` on bytes scalar).
#[inline(always)]
pub(super) fn at_least(value: u8, minimum: u8) -> u8 {
    0u8.wrapping_sub(u8::from(value.max(minimum) == value))
}

/// Hue shifted by half a turn, so that neighbourhoods straddling 0 become contiguous.
/// Branch-free so that the row loop vectorises.
#[inline(always)]
pub(super) fn shift_half_turn(hue: u8) -> u8 {
    let wraps = u8::from(hue >= 90);
    hue.wrapping_add(90).wrapping_sub(wraps.wrapping_mul(180))
}

/// `output[k] = combine(input[k], input[k + 1], input[k + 2])`, written over equal-length
/// slices so that the compiler drops bounds checks and vectorises.
#[inline(always)]
pub(super) fn three_way(output: &mut [u8], input: &[u8], combine: impl Fn(u8, u8) -> u8) {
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
pub(super) struct RowWindow {
    pub(super) minimum: Vec<u8>,
    pub(super) maximum: Vec<u8>,
    pub(super) shifted_minimum: Vec<u8>,
    pub(super) shifted_maximum: Vec<u8>,
    pub(super) valid: Vec<u8>,
}

impl RowWindow {
    pub(super) fn new(columns: usize) -> Self {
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
pub(super) enum Row<'a> {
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
pub(super) const LANES: usize = 4;

/// Pixels per block of `add_in_lanes`; a block holding only discards is skipped, which keeps
/// mostly grey ROIs cheap.
pub(super) const BLOCK: usize = 16;

/// `lanes[k % LANES][bins[k]] += 1` for every k, skipping blocks whose bins are all `discard`
/// (the bin that collects what is not counted; it is never read).
#[inline(always)]
pub(super) fn add_in_lanes(lanes: &mut [Vec<u32>; LANES], bins: &[u16], discard: u16) {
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
pub(super) fn sum_lanes(lanes: impl IntoIterator<Item = Vec<u32>>) -> Vec<u32> {
    let mut lanes = lanes.into_iter();
    let mut total = lanes.next().unwrap_or_default();
    for lane in lanes {
        for (total, count) in total.iter_mut().zip(lane) {
            *total += count;
        }
    }
    total
}
