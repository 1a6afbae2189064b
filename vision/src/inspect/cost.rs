//! What a task will cost before it runs: work and memory per step, estimated from its
//! parameters, the template sizes and the frame size alone, so that a request asking for
//! minutes of CPU or gigabytes of memory (a Hough radius range of millions, hundreds of angles
//! over a large template) is refused with the figure instead of being started.
//!
//! Work is counted in millions of pixel visits (Mpx): one pass of a cheap per-pixel operation
//! over a 1-megapixel image is 1 Mpx. The estimates are upper bounds of the work's shape, not
//! timings; on the development machine 1,000 Mpx took 0.3 to 1 s of one core. What one OpenCV
//! call does cannot be interrupted once started, which is why these bounds exist at all (the
//! cancel flag stops the work between calls).

use opencv::core::Size;

use super::checks::CircleParams;
use super::locate::{LocateParams, pyramid_levels, rotation_margin};
use super::steps::{BlobCountStep, CircleStep, HeightRangeStep, HueSegmentStep};
use super::task::{StepKind, Task, Violation};

/// A step's estimated cost.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Cost {
    /// Millions of pixel visits.
    pub work_mpx: f64,
    /// Peak memory the step allocates, megabytes (derived template copies included).
    pub memory_mb: f64,
}

impl std::ops::Add for Cost {
    type Output = Cost;

    fn add(self, other: Cost) -> Cost {
        Cost {
            work_mpx: self.work_mpx + other.work_mpx,
            memory_mb: self.memory_mb.max(other.memory_mb),
        }
    }
}

/// The most one inspection may cost (the service's `inspection.max_work_mpx` and
/// `inspection.max_memory_mb`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    pub work_mpx: f64,
    pub memory_mb: f64,
}

const MPX: f64 = 1e6;
const MB: f64 = 1024.0 * 1024.0;

/// Share of a region's pixels taken as edge points by Hough's Canny (a generous share:
/// textured metal and noise give more edges than a clean part).
const EDGE_SHARE: f64 = 0.2;
/// Share of a region's pixels taken as candidate circle centres, each of which OpenCV's radius
/// estimation scans with a histogram of the whole radius range.
const CENTRE_SHARE: f64 = 0.001;
/// Passes of a cheap operation that one preprocessing (L*a*b*, CLAHE, median) or check
/// (threshold, components, segmentation) makes over its region.
const PASSES: f64 = 12.0;
/// Positions a finer pyramid level scores around the coarser peak (±2 px), per angle looked at
/// (the peak's and its two neighbours).
const REFINED_POSITIONS: f64 = 25.0 * 3.0;

fn area(size: Size) -> f64 {
    f64::from(size.width.max(0)) * f64::from(size.height.max(0))
}

/// `size` cut to the frame (a region may reach outside; only the inside is worked on).
fn within(size: Size, frame: Size) -> Size {
    Size::new(size.width.min(frame.width), size.height.min(frame.height))
}

/// A template search: turning and reducing the template at every angle (a stored template
/// keeps these, but the first search pays for them), reducing the window, scoring the top
/// level everywhere and each finer level around the peak.
fn locate(template: Size, frame: Size, params: &LocateParams) -> Cost {
    let angles = params.angles().len() as f64;
    let margin = rotation_margin(template, params);
    let core = Size::new(
        (template.width - 2 * margin).max(1),
        (template.height - 2 * margin).max(1),
    );
    let radius = i32::try_from(params.radius_px).unwrap_or(i32::MAX);
    let levels = pyramid_levels(core.width.min(core.height), radius);
    let reduce = 4f64.powi(levels as i32);
    let window = within(
        Size::new(
            template.width.saturating_add(radius.saturating_mul(2)),
            template.height.saturating_add(radius.saturating_mul(2)),
        ),
        frame,
    );
    let prepared = angles * area(template) * 2.0;
    let top_window = area(window) / reduce;
    let top_template = area(core) / reduce;
    let top_positions = (f64::from(window.width - core.width).max(0.0) / 2f64.powi(levels as i32)
        + 1.0)
        * (f64::from(window.height - core.height).max(0.0) / 2f64.powi(levels as i32) + 1.0);
    // OpenCV scores directly or by DFT, whichever is cheaper; the DFT costs a few dozen passes.
    let top =
        angles * (top_positions * top_template).min(40.0 * top_window.max(1.0).log2() * top_window);
    let finer = REFINED_POSITIONS * area(core) * 4.0 / 3.0;
    Cost {
        work_mpx: (prepared + area(window) * 3.0 + top + finer) / MPX,
        // The turned pyramids (4/3 of the core each), the window's pyramid, its score map.
        memory_mb: (angles * area(core) * 4.0 / 3.0 + area(window) * (4.0 / 3.0 + 4.0)) / MB,
    }
}

/// Hough circles over the located region and, once, over the template: edges vote along the
/// radius range in both directions, and every candidate centre is scanned with a histogram of
/// ten bins per pixel of the range (OpenCV 4.6's radius estimation).
fn circle(region: Size, params: &CircleParams) -> Cost {
    let range = f64::from(params.max_radius_px) - f64::from(params.min_radius_px) + 1.0;
    let pixels = area(region);
    let centres = (pixels * CENTRE_SHARE).max(10.0);
    let one = pixels * (PASSES + 2.0 * EDGE_SHARE * range) + centres * 10.0 * range;
    Cost {
        work_mpx: 2.0 * one / MPX,
        memory_mb: (pixels * (4.0 + PASSES) + 10.0 * range * 4.0) / MB,
    }
}

fn passes(region: Size) -> Cost {
    Cost {
        work_mpx: PASSES * area(region) / MPX,
        memory_mb: PASSES * area(region) / MB,
    }
}

impl StepKind {
    /// The step's cost on a `frame`-sized image, `template` being the size of the template it
    /// works on (a circle's is its located template's; none where it names an unknown one,
    /// which fails the step without work). A fixtured region moves but keeps its size, so the
    /// frame only cuts it.
    pub fn cost(&self, frame: Size, template: Option<Size>) -> Cost {
        let template = template.map(|size| within(size, frame));
        match self {
            StepKind::Locate(step) => {
                template.map_or_else(Cost::default, |size| locate(size, frame, &step.params()))
            }
            StepKind::Position(step) => template.map_or_else(Cost::default, |size| {
                locate(size, frame, &step.params().locate) + passes(size)
            }),
            StepKind::Fixture(_) => Cost::default(),
            StepKind::Circle(step) => {
                template.map_or_else(Cost::default, |size| circle(size, &step.params()))
            }
            StepKind::ColorDiff(_) => template.map_or_else(Cost::default, passes),
            StepKind::HeightRange(HeightRangeStep { region, .. })
            | StepKind::BlobCount(BlobCountStep { region, .. })
            | StepKind::HueSegment(HueSegmentStep { region, .. }) => {
                passes(within(region.size(), frame))
            }
        }
    }
}

impl Task {
    /// The template a step works on: the one it names, or for a circle its locate step's.
    fn worked_template<'a>(&'a self, kind: &'a StepKind) -> Option<&'a str> {
        match kind {
            StepKind::Circle(CircleStep { locate, .. }) => self
                .steps
                .iter()
                .find(|earlier| earlier.name == *locate)
                .and_then(|earlier| earlier.kind.template()),
            other => other.template(),
        }
    }

    /// The steps whose cost on a `frame`-sized image is beyond `budget`, each at its path with
    /// the estimate and the limit, or the task as a whole (`steps`) when only the sum is, and
    /// the parameters beyond what their region allows (a circle larger than its region);
    /// `template` tells a named template's size.
    pub fn over_budget(
        &self,
        frame: Size,
        template: impl Fn(&str) -> Option<Size>,
        budget: &Budget,
    ) -> Vec<Violation> {
        let mut violations = Vec::new();
        let mut total = Cost::default();
        for (index, step) in self.steps.iter().enumerate() {
            let size = self.worked_template(&step.kind).and_then(&template);
            if let (StepKind::Circle(params), Some(size)) = (&step.kind, size) {
                // No circle centred in the region and larger than its diagonal has a point in it.
                let diagonal = f64::from(size.width).hypot(f64::from(size.height)).ceil();
                if f64::from(params.max_radius_px) > diagonal {
                    violations.push(Violation {
                        path: format!("steps[{index}].max_radius_px"),
                        message: format!(
                            "{} is beyond the {diagonal:.0} px diagonal of the {}x{} region it searches",
                            params.max_radius_px, size.width, size.height
                        ),
                    });
                    continue;
                }
            }
            let cost = step.kind.cost(frame, size);
            total = total + cost;
            if let Some(message) = beyond(cost, budget) {
                violations.push(Violation {
                    path: format!("steps[{index}]"),
                    message: format!("'{}' {message}", step.name),
                });
            }
        }
        if violations.is_empty()
            && let Some(message) = beyond(total, budget)
        {
            violations.push(Violation {
                path: "steps".into(),
                message: format!("together {message}"),
            });
        }
        violations
    }
}

/// What is over the budget, said with the estimate, the limit and what lowers it.
fn beyond(cost: Cost, budget: &Budget) -> Option<String> {
    let mut over = Vec::new();
    if cost.work_mpx > budget.work_mpx {
        over.push(format!(
            "about {:.0} Mpx of work, the limit being {:.0} (inspection.max_work_mpx)",
            cost.work_mpx, budget.work_mpx
        ));
    }
    if cost.memory_mb > budget.memory_mb {
        over.push(format!(
            "about {:.0} MB of memory, the limit being {:.0} (inspection.max_memory_mb)",
            cost.memory_mb, budget.memory_mb
        ));
    }
    (!over.is_empty()).then(|| {
        format!(
            "would take {}: narrow its radius range, search radius, rotation range or region",
            over.join(" and ")
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const FRAME: Size = Size {
        width: 4608,
        height: 3288,
    };

    fn ring_task(min_radius_px: i32, max_radius_px: i32) -> Task {
        Task::from_toml(&format!(
            r#"
            name = "housing"
            [[steps]]
            name = "ring"
            kind = "locate"
            template = "ring"
            min_score = 0.5
            [[steps]]
            name = "intact"
            kind = "circle"
            locate = "ring"
            min_radius_px = {min_radius_px}
            max_radius_px = {max_radius_px}
            "#
        ))
        .unwrap()
    }

    /// One step of `kind` with `parameters` (TOML).
    fn step(kind: &str, parameters: &str) -> StepKind {
        let task = Task::from_toml(&format!(
            "name = \"one\"\n[[steps]]\nname = \"it\"\nkind = \"{kind}\"\n{parameters}"
        ))
        .unwrap();
        task.steps[0].kind.clone()
    }

    fn ring_size(_: &str) -> Option<Size> {
        Some(Size::new(800, 600))
    }

    const BUDGET: Budget = Budget {
        work_mpx: 2000.0,
        memory_mb: 512.0,
    };

    #[test]
    fn a_paper_sized_ring_is_cheap_and_a_radius_range_of_millions_is_refused_by_its_step() {
        let task = ring_task(240, 280);
        assert!(task.over_budget(FRAME, ring_size, &BUDGET).is_empty());
        let cost = task.steps[1].kind.cost(FRAME, ring_size("ring"));
        assert!(cost.work_mpx < 100.0, "{cost:?}");
        // Beyond the region's diagonal: refused by the bound, whatever the budget.
        let refused = ring_task(10, 20_000_000).over_budget(FRAME, ring_size, &BUDGET);
        assert_eq!(refused.len(), 1, "{refused:?}");
        assert_eq!(refused[0].path, "steps[1].max_radius_px");
        assert!(
            refused[0].message.contains("1000 px diagonal"),
            "{}",
            refused[0].message
        );
        // Within it but over a small budget: refused by the estimate, named by its step.
        let small = Budget {
            work_mpx: 200.0,
            ..BUDGET
        };
        let refused = ring_task(10, 1000).over_budget(FRAME, ring_size, &small);
        assert_eq!(refused.len(), 1, "{refused:?}");
        assert_eq!(refused[0].path, "steps[1]");
        assert!(
            refused[0].message.contains("inspection.max_work_mpx"),
            "{}",
            refused[0].message
        );
    }

    #[test]
    fn hundreds_of_angles_over_a_large_template_are_refused_for_their_memory() {
        let search = |step_deg: f64| {
            step(
                "locate",
                &format!(
                    "template = \"big\"\nradius_px = 61\nrotation = {{ max_deg = 20, step_deg = {step_deg} }}"
                ),
            )
        };
        let big = Some(Size::new(2000, 2000));
        let fine = search(0.1).cost(FRAME, big);
        // 401 turned copies of the template's 1316 px core: about 0.9 GB.
        assert!(fine.memory_mb > 800.0, "{fine:?}");
        assert!(search(2.0).cost(FRAME, big).memory_mb < 150.0);
        // Twice the angles, about twice the memory and work.
        let half = search(0.2).cost(FRAME, big);
        assert!(
            (fine.memory_mb / half.memory_mb - 2.0).abs() < 0.1,
            "{fine:?} {half:?}"
        );
    }

    #[test]
    fn a_region_is_costed_only_where_it_lies_in_the_frame() {
        let blobs = |region: String| {
            step(
                "blob_count",
                &format!("region = {region}\nmin_area_px = 10\nmin_count = 1\nmax_count = 5"),
            )
        };
        let huge = blobs(format!("[0, 0, {}, {}]", i32::MAX, i32::MAX));
        let whole = blobs(format!("[0, 0, {}, {}]", FRAME.width, FRAME.height));
        assert_eq!(huge.cost(FRAME, None), whole.cost(FRAME, None));
    }
}
