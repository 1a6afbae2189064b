//! Subpixel peaks: a parabola through a sampled maximum and its two neighbours.

/// Where a parabola through three equally spaced values peaks, relative to the middle one, in
/// steps (-0.5..0.5); 0 when they do not bend down (a flat or rising run has no inner peak).
pub(crate) fn parabola_vertex(before: f64, peak: f64, after: f64) -> f64 {
    let curvature = before - 2.0 * peak + after;
    if curvature < 0.0 {
        (0.5 * (before - after) / curvature).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sampled_parabola_gives_back_its_vertex() {
        // y = -(x - 0.3)^2 sampled at -1, 0, 1.
        let sample = |x: f64| -(x - 0.3) * (x - 0.3);
        let vertex = parabola_vertex(sample(-1.0), sample(0.0), sample(1.0));
        assert!((vertex - 0.3).abs() < 1e-12, "{vertex}");
        assert_eq!(parabola_vertex(1.0, 1.0, 1.0), 0.0);
        // A neighbour above the sample: the peak lies beyond, clamped to half a step.
        assert_eq!(parabola_vertex(0.0, 1.0, 1.9), 0.5);
    }
}
