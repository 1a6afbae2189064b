//! Plots for people: the uncertainty curve I(i) with its minima, like Fig. 5 of the ROVIS
//! paper, as a self-contained SVG.

use std::fmt::Write;

use crate::segment::{HUE_STEPS, UncertaintyCurve, UncertaintyMinimum};

const WIDTH: f64 = 720.0;
const HEIGHT: f64 = 300.0;
const MARGIN: f64 = 40.0;

/// SVG of I(i) over i = 0..179 at the curve's width; increments without objects leave gaps;
/// each minimum is marked and labelled with its interval.
pub fn uncertainty_svg(
    curve: &UncertaintyCurve,
    minima: &[UncertaintyMinimum],
    title: &str,
) -> String {
    let finite: Vec<f64> = curve
        .points
        .iter()
        .filter_map(|point| point.uncertainty)
        .collect();
    let top = finite.iter().copied().fold(0.0_f64, f64::max).max(0.5);
    let x = |increment: f64| MARGIN + increment / (HUE_STEPS as f64 - 1.0) * (WIDTH - 2.0 * MARGIN);
    let y = |value: f64| HEIGHT - MARGIN - value / top * (HEIGHT - 2.0 * MARGIN);
    let mut svg = svg_start(WIDTH, HEIGHT, MARGIN, title);
    // Axes with hue ticks every 30 steps and the top value.
    let _ = write!(
        svg,
        r##"<path d="M{MARGIN} {0} V{1} H{2}" stroke="black" fill="none"/>"##,
        MARGIN,
        HEIGHT - MARGIN,
        WIDTH - MARGIN
    );
    for tick in (0..HUE_STEPS).step_by(30) {
        let position = x(tick as f64);
        let _ = write!(
            svg,
            r##"<text x="{position:.1}" y="{:.1}" text-anchor="middle">{tick}</text>"##,
            HEIGHT - MARGIN + 15.0
        );
    }
    let _ = write!(
        svg,
        r##"<text x="{:.1}" y="{:.1}" text-anchor="end">{top:.2}</text>"##,
        MARGIN - 4.0,
        y(top) + 4.0
    );
    let _ = write!(
        svg,
        r##"<text x="{:.1}" y="{:.1}">I (bits)</text>"##,
        MARGIN + 4.0,
        MARGIN - 6.0
    );
    let _ = write!(
        svg,
        r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">increment i (hue steps), w = {}</text>"##,
        WIDTH / 2.0,
        HEIGHT - 6.0,
        curve.width
    );
    // The curve, one polyline per run of increments that hold objects.
    let mut run: Vec<String> = Vec::new();
    let flush = |run: &mut Vec<String>, svg: &mut String| {
        if !run.is_empty() {
            let _ = write!(
                svg,
                r##"<polyline class="curve" points="{}" stroke="#1f5fbf" stroke-width="1.5" fill="none"/>"##,
                run.join(" ")
            );
            run.clear();
        }
    };
    for point in &curve.points {
        match point.uncertainty {
            Some(value) => run.push(format!(
                "{:.1},{:.1}",
                x(f64::from(point.increment)),
                y(value)
            )),
            None => flush(&mut run, &mut svg),
        }
    }
    flush(&mut run, &mut svg);
    for minimum in minima {
        let (cx, cy) = (x(f64::from(minimum.increment)), y(minimum.uncertainty));
        let end = (u32::from(minimum.increment) + u32::from(minimum.width)) % HUE_STEPS as u32;
        let _ = write!(
            svg,
            r##"<circle class="minimum" cx="{cx:.1}" cy="{cy:.1}" r="4" fill="#d03030"/>"##
        );
        let _ = write!(
            svg,
            r##"<text x="{cx:.1}" y="{:.1}" text-anchor="middle" fill="#d03030">[{}, {end}]</text>"##,
            cy - 8.0,
            minimum.increment
        );
    }
    svg.push_str("</svg>");
    svg
}

/// An SVG document's start, as every picture here begins: its size, a white page, the title
/// at the top left `left` from the edge. The caller closes it with `</svg>`.
pub(crate) fn svg_start(width: f64, height: f64, left: f64, title: &str) -> String {
    let mut svg = String::new();
    let _ = write!(
        svg,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="11">"##
    );
    let _ = write!(svg, r##"<rect width="100%" height="100%" fill="white"/>"##);
    let _ = write!(
        svg,
        r##"<text x="{left}" y="18" font-size="13">{}</text>"##,
        escape(title)
    );
    svg
}

pub(crate) fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::CurvePoint;

    #[test]
    fn draws_one_line_per_object_run_and_marks_each_minimum() {
        let points = (0..180u8)
            .map(|increment| {
                let uncertainty = match increment {
                    10..=30 => Some(0.1 + f64::from(increment.abs_diff(20)) * 0.05),
                    100..=120 => Some(0.3),
                    _ => None,
                };
                CurvePoint {
                    increment,
                    segmented: 100,
                    interior: 90,
                    uncertainty,
                }
            })
            .collect();
        let curve = UncertaintyCurve { width: 20, points };
        let minimum = UncertaintyMinimum {
            increment: 20,
            width: 20,
            uncertainty: 0.1,
            segmented: 100,
            interior: 90,
            prominence: f64::INFINITY,
        };
        let svg = uncertainty_svg(&curve, &[minimum], "bumblebee <left>");
        assert_eq!(svg.matches(r#"class="curve""#).count(), 2);
        assert_eq!(svg.matches(r#"class="minimum""#).count(), 1);
        assert!(svg.contains("[20, 40]") && svg.contains("bumblebee &lt;left&gt;"));
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
    }
}
