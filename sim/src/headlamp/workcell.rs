//! The workcell's run: the shipped tasks' templates cut from the nominal assembly, and the
//! sequence of good and defective assemblies the synthetic workcell camera shows.

use opencv::core::Rect;

use super::*;
use rovis_vision::VisionError;

/// A template of the paper's four inspection tasks: a rectangle of the nominal image
/// ([`Variation::NONE`]); the tasks in `deploy/tasks` refer to these names.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TemplateSpec {
    pub name: &'static str,
    pub description: &'static str,
    pub rect: Rect,
}

/// The workcell's templates, cut from the nominal image (housing centred, not turned).
pub const TEMPLATES: [TemplateSpec; 4] = [
    TemplateSpec {
        name: "ring",
        description: "the circular housing feature with the maker's mark beside it",
        rect: Rect::new(1104, 994, 800, 600),
    },
    TemplateSpec {
        name: "screw_base",
        description: "the nut and flange the adjusting screw stands in",
        rect: Rect::new(2894, 1074, 220, 140),
    },
    TemplateSpec {
        name: "lwr",
        description: "the LWR drive",
        rect: Rect::new(1824, 1964, 460, 320),
    },
    TemplateSpec {
        name: "bulb",
        description: "the bulb holder",
        rect: Rect::new(2994, 1804, 520, 520),
    },
];

/// The workcell's templates cut from the nominal image, by name: what template selection on
/// the nominal assembly stores.
pub fn workcell_templates()
-> Result<std::collections::HashMap<String, rovis_vision::inspect::Template>, VisionError> {
    let nominal = headlamp(&HeadlampAssembly::GOOD, &Variation::NONE, 1)?.image;
    TEMPLATES
        .iter()
        .map(|spec| {
            let template = rovis_vision::inspect::Template::new(
                rovis_vision::inspect::checks::region(&nominal, spec.rect)?,
                spec.rect,
            );
            Ok((spec.name.to_owned(), template))
        })
        .collect()
}

/// Above the screw base in the nominal image: where the screw stands (the screw task's region).
pub const SCREW_AREA: Rect = Rect::new(2934, 564, 140, 520);

/// The defects the workcell camera shows in turn: what is wrong, which of the paper's four
/// checks rejects it (the tasks of `deploy/tasks`), and the assembly.
pub(super) const WORKCELL_DEFECTS: [(&str, &str, HeadlampAssembly); 9] = [
    (
        "ring damaged",
        "housing",
        HeadlampAssembly {
            ring_damaged: true,
            ..HeadlampAssembly::GOOD
        },
    ),
    (
        "screw too high (420 px)",
        "screw",
        HeadlampAssembly {
            screw_height_px: 420.0,
            ..HeadlampAssembly::GOOD
        },
    ),
    (
        "screw too low (200 px)",
        "screw",
        HeadlampAssembly {
            screw_height_px: 200.0,
            ..HeadlampAssembly::GOOD
        },
    ),
    (
        "LWR drive displaced (40, -25) px",
        "lwr_drive",
        HeadlampAssembly {
            lwr: Placement::Displaced(40.0, -25.0),
            ..HeadlampAssembly::GOOD
        },
    ),
    (
        "LWR drive turned 8°",
        "lwr_drive",
        HeadlampAssembly {
            lwr: Placement::Rotated(8.0),
            ..HeadlampAssembly::GOOD
        },
    ),
    (
        "LWR drive missing",
        "lwr_drive",
        HeadlampAssembly {
            lwr: Placement::Missing,
            ..HeadlampAssembly::GOOD
        },
    ),
    (
        "bulb holder displaced (-30, 35) px",
        "bulb_holder",
        HeadlampAssembly {
            bulb_holder: Placement::Displaced(-30.0, 35.0),
            ..HeadlampAssembly::GOOD
        },
    ),
    (
        "bulb holder turned -6°",
        "bulb_holder",
        HeadlampAssembly {
            bulb_holder: Placement::Rotated(-6.0),
            ..HeadlampAssembly::GOOD
        },
    ),
    (
        "bulb holder missing",
        "bulb_holder",
        HeadlampAssembly {
            bulb_holder: Placement::Missing,
            ..HeadlampAssembly::GOOD
        },
    ),
];

/// The `index`-th assembly the workcell camera shows (from 0): `good_per_defect` good ones, then
/// the next defect, cycling through every defect; with what is wrong with it ("good" when
/// nothing). A line that makes mostly good parts is `good_per_defect` > 1.
pub fn workcell_assembly(index: u64, good_per_defect: u32) -> (HeadlampAssembly, &'static str) {
    let period = u64::from(good_per_defect) + 1;
    if index % period < u64::from(good_per_defect) {
        return (HeadlampAssembly::GOOD, "good");
    }
    let (label, _, assembly) = WORKCELL_DEFECTS[(index / period) as usize % WORKCELL_DEFECTS.len()];
    (assembly, label)
}

/// Frame `index` of the synthetic workcell camera: its assembly (from
/// [`workcell_assembly`]) with its own play on the fixture and light, reproducible from
/// `seed`, and what is wrong with it.
pub fn workcell_frame(
    index: u64,
    seed: u64,
    good_per_defect: u32,
) -> Result<(HeadlampScene, &'static str), VisionError> {
    let (assembly, label) = workcell_assembly(index, good_per_defect);
    let frame_seed = seed.wrapping_mul(1_000_003).wrapping_add(index);
    Ok((
        headlamp(&assembly, &Variation::WORKCELL, frame_seed)?,
        label,
    ))
}

/// Which of the paper's four checks (the tasks of `deploy/tasks`) rejects a workcell assembly
/// with this label (from [`workcell_assembly`]); `None` for a good one, which all pass. A
/// defect fails exactly one check: the others look elsewhere on the housing.
pub fn rejected_by(label: &str) -> Option<&'static str> {
    WORKCELL_DEFECTS
        .iter()
        .find(|(defect, _, _)| *defect == label)
        .map(|(_, check, _)| *check)
}
