//! Significant local minima of the uncertainty curve: each is one object's hue interval.

use super::{HUE_STEPS, UncertaintyCurve};

/// What makes a minimum significant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinimaParams {
    /// Fewer segmented pixels than this is noise, not an object (a 4 cm bottle at 1 m covers
    /// several thousand pixels at 1024x768; a few hundred still make a small object).
    pub min_area_px: u32,
    /// How far I must rise (in bits) on both sides before reaching a lower minimum. Kept tiny:
    /// the curve integrates over thousands of pixels and is smooth, while an object whose hue
    /// neighbours another's sits on a shoulder of the curve with a prominence of a few
    /// thousandths of a bit.
    pub min_prominence: f64,
    /// Minima closer than this (hue steps) are one dent of the curve; the lower one is kept.
    /// Small on purpose: objects of similar but different hue (a light and a dark green) make
    /// nearby minima, and suppressing one would lose its objects; the same region found by two
    /// intervals is merged later, by place.
    pub min_hue_separation: u8,
}

impl Default for MinimaParams {
    fn default() -> Self {
        Self {
            min_area_px: 200,
            min_prominence: 0.05,
            min_hue_separation: 10,
        }
    }
}

/// One significant minimum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncertaintyMinimum {
    /// The interval [increment, increment + width].
    pub increment: u8,
    pub width: u8,
    pub uncertainty: f64,
    pub segmented: u32,
    pub interior: u32,
    /// Rise to the lower of the two barriers around it; infinite when increments without
    /// objects separate it from every lower point.
    pub prominence: f64,
}

/// The significant minima, lowest uncertainty first. Increments without objects act as
/// infinitely high barriers, so an object alone in its part of the hue circle always counts.
pub fn find_minima(curve: &UncertaintyCurve, params: &MinimaParams) -> Vec<UncertaintyMinimum> {
    let steps = curve.points.len();
    if steps != HUE_STEPS {
        return Vec::new();
    }
    let value = |index: usize| {
        curve.points[index % steps]
            .uncertainty
            .unwrap_or(f64::INFINITY)
    };
    let mut candidates = Vec::new();
    for index in 0..steps {
        let here = value(index);
        let point = &curve.points[index];
        if !here.is_finite() || point.segmented < params.min_area_px {
            continue;
        }
        // Plateaus count once: at their last step, then moved to their middle.
        if !(here <= value(index + steps - 1) && here < value(index + 1)) {
            continue;
        }
        let (mut start, mut run) = (index, 0);
        while run < steps - 1 && value(start + steps - 1) == here {
            start = (start + steps - 1) % steps;
            run += 1;
        }
        let middle = (start + run / 2) % steps;
        let prominence =
            rise(&value, index, here, steps, 1).min(rise(&value, start, here, steps, steps - 1));
        if prominence >= params.min_prominence {
            let chosen = &curve.points[middle];
            candidates.push(UncertaintyMinimum {
                increment: chosen.increment,
                width: curve.width,
                uncertainty: here,
                segmented: chosen.segmented,
                interior: chosen.interior,
                prominence,
            });
        }
    }
    candidates.sort_by(|a, b| {
        a.uncertainty
            .total_cmp(&b.uncertainty)
            .then(b.segmented.cmp(&a.segmented))
    });
    let mut chosen: Vec<UncertaintyMinimum> = Vec::new();
    for candidate in candidates {
        let separated = chosen.iter().all(|kept| {
            hue_distance(kept.increment, candidate.increment) >= params.min_hue_separation
        });
        if separated {
            chosen.push(candidate);
        }
    }
    chosen
}

/// Highest value passed walking from `from` in direction `step` (1 or steps-1) until a value
/// lower than `level`, minus `level`; infinite if an object-free increment comes first or the
/// walk goes all the way round.
fn rise(value: &impl Fn(usize) -> f64, from: usize, level: f64, steps: usize, step: usize) -> f64 {
    let mut highest = level;
    let mut index = from;
    for _ in 1..steps {
        index = (index + step) % steps;
        let here = value(index);
        if !here.is_finite() {
            return f64::INFINITY;
        }
        if here < level {
            return highest - level;
        }
        highest = highest.max(here);
    }
    f64::INFINITY
}

/// Distance between two increments on the hue circle.
pub fn hue_distance(a: u8, b: u8) -> u8 {
    let difference = (i32::from(a) - i32::from(b)).rem_euclid(HUE_STEPS as i32);
    difference.min(HUE_STEPS as i32 - difference) as u8
}
