//! 8-connected components of a binary image, labelled by runs rather than by pixels.
//!
//! The closed loop labels one mask per candidate interval (eleven or so per request), and an
//! interval's mask is sparse: a few objects and scattered noise. OpenCV's
//! `connectedComponentsWithStats` visits and writes every pixel of a full-size label image,
//! about 0.7 ms for the fridge ROI; joining the foreground's horizontal runs row to row costs
//! a pass over the bytes and a union-find over the runs, a tenth of that. The components are
//! the same sets of pixels, and area, box and centroid are computed as OpenCV computes them
//! (integer sums, divided once), so they are equal to its values to the last bit.

use opencv::core::{CV_8U, Mat, Rect};
use opencv::prelude::*;

use crate::VisionError;

/// A horizontal run of foreground pixels: columns `start..end` of `row`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Run {
    row: i32,
    start: i32,
    end: i32,
}

/// One 8-connected component: its pixels (as runs) and the statistics OpenCV reports for it.
#[derive(Debug, Clone)]
pub struct Component {
    pub area_px: u32,
    /// In the labelled image's coordinates.
    pub bbox: Rect,
    /// Centre of mass (pixel centres on whole numbers).
    pub centroid: (f64, f64),
    runs: Vec<Run>,
}

impl Component {
    /// The component's pixels as a mask of its box: 255 inside, 0 elsewhere.
    pub fn mask(&self) -> Result<Mat, VisionError> {
        let mut mask = Mat::zeros(self.bbox.height, self.bbox.width, CV_8U)?.to_mat()?;
        for run in &self.runs {
            let row = mask.at_row_mut::<u8>(run.row - self.bbox.y)?;
            row[(run.start - self.bbox.x) as usize..(run.end - self.bbox.x) as usize].fill(255);
        }
        Ok(mask)
    }
}

/// The 8-connected components of an image `rows` x `columns` whose foreground
/// `foreground_row(row, bytes)` writes row by row (non-zero is foreground), with at least
/// `min_area_px` pixels; largest first, equal areas in the raster order of their first pixel.
pub fn components(
    rows: i32,
    columns: i32,
    min_area_px: u32,
    mut foreground_row: impl FnMut(i32, &mut [u8]) -> Result<(), VisionError>,
) -> Result<Vec<Component>, VisionError> {
    let mut runs: Vec<Run> = Vec::new();
    let mut parent: Vec<usize> = Vec::new();
    let mut bytes = vec![0u8; columns as usize];
    // The runs of the previous row: runs[previous.clone()].
    let mut previous = 0..0;
    for row in 0..rows {
        foreground_row(row, &mut bytes)?;
        let first = runs.len();
        let mut column = 0;
        while let Some(start) = next_where(&bytes, column, true) {
            let end = next_where(&bytes, start, false).unwrap_or(bytes.len());
            runs.push(Run {
                row,
                start: start as i32,
                end: end as i32,
            });
            parent.push(runs.len() - 1);
            column = end;
        }
        // Join each new run to the previous row's runs it touches, diagonals included: the
        // runs are sorted by column, so one pass over both rows finds every touching pair.
        let current = first..runs.len();
        let mut above = previous.start;
        for index in current.clone() {
            let run = runs[index];
            while above < previous.end && runs[above].end < run.start {
                above += 1;
            }
            let mut candidate = above;
            while candidate < previous.end && runs[candidate].start <= run.end {
                union(&mut parent, index, candidate);
                candidate += 1;
            }
        }
        previous = current;
    }
    Ok(collect(&runs, &mut parent, min_area_px))
}

/// The first index from `from` whose byte is foreground (`true`) or background (`false`),
/// skipping eight bytes at a time where none can be: masks are mostly long stretches of one
/// or the other.
fn next_where(bytes: &[u8], from: usize, foreground: bool) -> Option<usize> {
    let mut index = from;
    let skip = if foreground { 0u64 } else { u64::MAX };
    while index + 8 <= bytes.len() {
        let word = u64::from_ne_bytes(bytes[index..index + 8].try_into().ok()?);
        // Background words are all zero; foreground words all 0xFF (see the callers).
        if word != skip {
            break;
        }
        index += 8;
    }
    bytes[index..]
        .iter()
        .position(|&byte| (byte != 0) == foreground)
        .map(|offset| index + offset)
}

/// The components of a CV_8U mask's non-zero pixels.
pub fn mask_components(mask: &Mat, min_area_px: u32) -> Result<Vec<Component>, VisionError> {
    if mask.typ() != CV_8U {
        return Err(VisionError::UnsupportedImage {
            reason: format!("expected an 8-bit mask (CV_8U), got type {}", mask.typ()),
        });
    }
    components(mask.rows(), mask.cols(), min_area_px, |row, bytes| {
        for (byte, value) in bytes.iter_mut().zip(mask.at_row::<u8>(row)?) {
            *byte = if *value != 0 { 0xFF } else { 0 };
        }
        Ok(())
    })
}

fn find(parent: &mut [usize], mut index: usize) -> usize {
    while parent[index] != index {
        parent[index] = parent[parent[index]];
        index = parent[index];
    }
    index
}

/// Joins two runs' sets; the root is the earlier run, so a set's root is its first run.
fn union(parent: &mut [usize], a: usize, b: usize) {
    let (a, b) = (find(parent, a), find(parent, b));
    if a != b {
        let (first, second) = if a < b { (a, b) } else { (b, a) };
        parent[second] = first;
    }
}

/// The sets of runs as components, with OpenCV's statistics.
fn collect(runs: &[Run], parent: &mut [usize], min_area_px: u32) -> Vec<Component> {
    #[derive(Clone, Copy)]
    struct Sums {
        area: u64,
        x: u64,
        y: u64,
        left: i32,
        top: i32,
        right: i32,
        bottom: i32,
    }
    // A set's root is its first run, met before the set's other runs: slots are made in the
    // raster order of the components' first pixels.
    let mut slot_of_root = vec![usize::MAX; runs.len()];
    let mut slots: Vec<Sums> = Vec::new();
    let mut slot_of_run = Vec::with_capacity(runs.len());
    for (index, run) in runs.iter().enumerate() {
        let root = find(parent, index);
        if slot_of_root[root] == usize::MAX {
            slot_of_root[root] = slots.len();
            slots.push(Sums {
                area: 0,
                x: 0,
                y: 0,
                left: run.start,
                top: run.row,
                right: run.end,
                bottom: run.row + 1,
            });
        }
        let slot = slot_of_root[root];
        slot_of_run.push(slot);
        let sums = &mut slots[slot];
        let length = (run.end - run.start) as u64;
        sums.area += length;
        // The columns start..end summed: (start + end - 1) * length / 2, exact in integers.
        sums.x += (run.start as u64 + run.end as u64 - 1) * length / 2;
        sums.y += run.row as u64 * length;
        sums.left = sums.left.min(run.start);
        sums.right = sums.right.max(run.end);
        sums.bottom = sums.bottom.max(run.row + 1);
    }
    let mut kept: Vec<Option<Component>> = slots
        .iter()
        .map(|sums| {
            (sums.area >= u64::from(min_area_px)).then(|| Component {
                area_px: sums.area as u32,
                bbox: Rect::new(
                    sums.left,
                    sums.top,
                    sums.right - sums.left,
                    sums.bottom - sums.top,
                ),
                centroid: (
                    sums.x as f64 / sums.area as f64,
                    sums.y as f64 / sums.area as f64,
                ),
                runs: Vec::new(),
            })
        })
        .collect();
    for (run, slot) in runs.iter().zip(slot_of_run) {
        if let Some(component) = &mut kept[slot] {
            component.runs.push(*run);
        }
    }
    let mut found: Vec<Component> = kept.into_iter().flatten().collect();
    found.sort_by_key(|component| std::cmp::Reverse(component.area_px));
    found
}
