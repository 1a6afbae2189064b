//! The experiment's report: Table I and the depth by class as Markdown, Fig. 8 as SVG.

use std::fmt::Write;

use super::{Experiment, Method, Sample};
use crate::ObjectClass;

/// One plotted level: illuminance, mean position error of the objects found (`None`: none
/// found), and whether any object was lost.
type PlotPoint = (f64, Option<f64>, bool);
/// One line of Fig. 8: a method at a colour temperature.
type Series = (Method, f64, Vec<PlotPoint>);

impl Experiment {
    /// Table I as Markdown: per method, max / mean / standard deviation of the errors in
    /// millimetres, the detection rate, and how often the depth error was within the claimed 2σ.
    pub fn table_markdown(&self) -> String {
        let mut table = String::from(
            "| method | statistic | \\|Xe\\| (mm) | \\|Ye\\| (mm) | \\|Ze\\| (mm) | \\|He/We\\| (mm) | detected | \\|Ze\\| ≤ 2σ |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n",
        );
        for summary in &self.summaries {
            for (name, values) in [
                ("max", summary.max),
                ("mean", summary.mean),
                ("std", summary.std),
            ] {
                let _ = writeln!(
                    table,
                    "| {} | {name} | {:.2} | {:.2} | {:.2} | {:.2} | {}/{} | {:.0} % |",
                    summary.method.name(),
                    values[0] * 1e3,
                    values[1] * 1e3,
                    values[2] * 1e3,
                    values[3] * 1e3,
                    summary.detected,
                    summary.total,
                    summary.within_two_sigma * 1e2
                );
            }
        }
        table
    }

    /// The share of the closed loop's `class` objects whose true position lies inside the 95 %
    /// ellipsoid of the covariance claimed for it: 0.95 or more when the covariance is honest.
    /// `None` takes every class.
    pub fn inside_ellipsoid(&self, class: Option<ObjectClass>) -> f64 {
        let distances: Vec<f64> = self
            .samples
            .iter()
            .filter(|sample| sample.method == Method::ClosedLoop)
            .filter(|sample| class.is_none_or(|class| sample.class == class))
            .filter_map(|sample| sample.mahalanobis_squared)
            .collect();
        distances
            .iter()
            .filter(|distance| **distance <= super::CHI_SQUARED_3_95)
            .count() as f64
            / distances.len().max(1) as f64
    }

    /// The closed loop's depth by object class as Markdown: where the error comes from.
    pub fn depth_by_class_markdown(&self) -> String {
        let mut table = String::from(
            "| class | objects found | mean \\|Ze\\| (mm) | max \\|Ze\\| (mm) | mean Ze (mm) | mean σ (mm) | \\|Ze\\| ≤ 2σ | inside the 95 % ellipsoid |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n",
        );
        for class in ObjectClass::ALL {
            let of_class: Vec<&Sample> = self
                .samples
                .iter()
                .filter(|sample| sample.method == Method::ClosedLoop && sample.class == class)
                .collect();
            let depths: Vec<(f64, f64)> =
                of_class.iter().filter_map(|sample| sample.depth).collect();
            if of_class.is_empty() {
                continue;
            }
            let count = depths.len().max(1) as f64;
            let inside = self.inside_ellipsoid(Some(class));
            let within = depths
                .iter()
                .filter(|(error, sigma)| error.abs() <= 2.0 * sigma)
                .count() as f64
                / count;
            let _ = writeln!(
                table,
                "| {} | {}/{} | {:.2} | {:.2} | {:+.2} | {:.2} | {:.0} % | {:.0} % |",
                class.name(),
                depths.len(),
                of_class.len(),
                depths.iter().map(|(error, _)| error.abs()).sum::<f64>() / count * 1e3,
                depths
                    .iter()
                    .map(|(error, _)| error.abs())
                    .fold(0.0, f64::max)
                    * 1e3,
                depths.iter().map(|(error, _)| error).sum::<f64>() / count * 1e3,
                depths.iter().map(|(_, sigma)| sigma).sum::<f64>() / count * 1e3,
                within * 1e2,
                inside * 1e2,
            );
        }
        table
    }

    /// Fig. 8 as SVG: the mean position error (over the objects found) against illuminance,
    /// both methods, both colour temperatures; levels where a method lost an object are marked.
    pub fn plot_svg(&self) -> String {
        const WIDTH: f64 = 720.0;
        const HEIGHT: f64 = 340.0;
        const MARGIN: f64 = 64.0;
        let mut levels: Vec<f64> = self.samples.iter().map(|sample| sample.lux).collect();
        levels.sort_by(f64::total_cmp);
        levels.dedup();
        let mut temperatures: Vec<f64> = self.samples.iter().map(|sample| sample.kelvin).collect();
        temperatures.sort_by(f64::total_cmp);
        temperatures.dedup();
        let series: Vec<Series> = [Method::OpenLoop, Method::ClosedLoop]
            .into_iter()
            .flat_map(|method| temperatures.iter().map(move |kelvin| (method, *kelvin)))
            .map(|(method, kelvin)| {
                let points = levels
                    .iter()
                    .map(|lux| {
                        let here: Vec<&Sample> = self
                            .samples
                            .iter()
                            .filter(|sample| {
                                sample.method == method
                                    && sample.kelvin == kelvin
                                    && sample.lux == *lux
                            })
                            .collect();
                        let found: Vec<f64> = here
                            .iter()
                            .filter_map(|sample| sample.errors)
                            .map(|errors| {
                                (errors[0].powi(2) + errors[1].powi(2) + errors[2].powi(2)).sqrt()
                            })
                            .collect();
                        let lost = found.len() < here.len();
                        let mean = (!found.is_empty())
                            .then(|| found.iter().sum::<f64>() / found.len() as f64);
                        (*lux, mean, lost)
                    })
                    .collect();
                (method, kelvin, points)
            })
            .collect();
        let top = series
            .iter()
            .flat_map(|(_, _, points)| points.iter().filter_map(|point| point.1))
            .fold(0.005_f64, f64::max)
            * 1e3;
        let (first, last) = (
            levels.first().copied().unwrap_or(0.0),
            levels.last().copied().unwrap_or(1.0),
        );
        let x =
            |lux: f64| MARGIN + (lux - first) / (last - first).max(1.0) * (WIDTH - 2.0 * MARGIN);
        let y = |millimetres: f64| HEIGHT - MARGIN - millimetres / top * (HEIGHT - 2.0 * MARGIN);
        let mut svg = String::new();
        let _ = write!(
            svg,
            r##"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-family="sans-serif" font-size="11"><rect width="100%" height="100%" fill="white"/>"##
        );
        let _ = write!(
            svg,
            r##"<text x="{MARGIN}" y="20" font-size="13">Mean 3D position error against illuminance (x marks a level where objects were lost)</text>"##
        );
        let _ = write!(
            svg,
            r##"<path d="M{MARGIN} {MARGIN} V{0} H{1}" stroke="black" fill="none"/>"##,
            HEIGHT - MARGIN,
            WIDTH - MARGIN
        );
        for lux in &levels {
            let _ = write!(
                svg,
                r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">{lux}</text>"##,
                x(*lux),
                HEIGHT - MARGIN + 15.0
            );
        }
        let _ = write!(
            svg,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">illuminance (lx)</text><text x="{:.1}" y="{:.1}" text-anchor="end">{top:.1} mm</text><text x="{:.1}" y="{:.1}" text-anchor="end">0</text>"##,
            WIDTH / 2.0,
            HEIGHT - 10.0,
            MARGIN - 4.0,
            y(top) + 4.0,
            MARGIN - 4.0,
            y(0.0) + 4.0
        );
        for (index, (method, kelvin, points)) in series.iter().enumerate() {
            let colour = match (method, *kelvin < 4000.0) {
                (Method::ClosedLoop, true) => "#c0392b",
                (Method::ClosedLoop, false) => "#1f5fbf",
                (Method::OpenLoop, true) => "#e67e22",
                (Method::OpenLoop, false) => "#16a085",
            };
            let dash = if *method == Method::OpenLoop {
                r#" stroke-dasharray="5 3""#
            } else {
                ""
            };
            let line: Vec<String> = points
                .iter()
                .filter_map(|(lux, mean, _)| {
                    mean.map(|mean| format!("{:.1},{:.1}", x(*lux), y(mean * 1e3)))
                })
                .collect();
            let _ = write!(
                svg,
                r##"<polyline class="series" points="{}" stroke="{colour}" stroke-width="1.5" fill="none"{dash}/>"##,
                line.join(" ")
            );
            for (lux, mean, lost) in points {
                if *lost {
                    let (cx, cy) = (x(*lux), y(mean.map_or(top, |mean| mean * 1e3)));
                    let _ = write!(
                        svg,
                        r##"<text class="lost" x="{cx:.1}" y="{:.1}" fill="{colour}" text-anchor="middle" font-size="14">x</text>"##,
                        cy + 5.0
                    );
                }
            }
            let _ = write!(
                svg,
                r##"<text x="{:.1}" y="{:.1}" fill="{colour}">{} {kelvin} K</text>"##,
                WIDTH - MARGIN - 150.0,
                MARGIN + 14.0 * index as f64,
                method.name()
            );
        }
        svg.push_str("</svg>");
        svg
    }
}
