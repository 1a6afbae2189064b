//! Synthetic headlamp assemblies for the inspection workcell: a 4608x3288 colour image of a
//! housing on its fixture with the four things the paper inspects, each good or defective.
//!
//! - the circular housing feature (a ring with a maker's mark beside it), intact or with a
//!   chunk missing;
//! - the adjusting screw above its base, at a chosen height (head and shaft appear as two
//!   parts, split by a bright washer);
//! - the LWR drive and the bulb holder, each placed correctly, displaced, rotated or missing.
//!
//! The whole housing sits on the fixture with play (shifted and turned a little per image), and
//! the light varies (gain, a slight colour cast, sensor noise), all from the seed, so every
//! generated image is reproducible. [`HeadlampScene::truth`] tells exactly where everything is.

use nalgebra::{Point2, Rotation2, Vector2};
use opencv::core::{CV_8UC3, Mat, Point, Rect, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;

use rovis_vision::VisionError;

/// The workcell camera's frame.
pub const HEADLAMP_WIDTH: i32 = 4608;
pub const HEADLAMP_HEIGHT: i32 = 3288;

/// Nominal places on the housing (housing frame: origin at its centre, x right, y down, px).
pub const RING_CENTER: (f64, f64) = (-900.0, -350.0);
pub const RING_RADIUS: f64 = 260.0;
const RING_THICKNESS: f64 = 40.0;
pub const SCREW_BASE_CENTER: (f64, f64) = (700.0, -500.0);
const SCREW_BASE_SIZE: (f64, f64) = (200.0, 120.0);
pub const LWR_CENTER: (f64, f64) = (-250.0, 480.0);
const LWR_SIZE: (f64, f64) = (440.0, 300.0);
pub const BULB_CENTER: (f64, f64) = (950.0, 420.0);
const BULB_RADIUS: f64 = 170.0;
const HOUSING_SIZE: (f64, f64) = (3500.0, 2350.0);

/// How a part sits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Placement {
    Correct,
    /// Moved on the housing by this many pixels (x, y).
    Displaced(f64, f64),
    /// Turned about its centre, degrees (counter-clockwise on screen).
    Rotated(f64),
    Missing,
}

/// What to build.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadlampAssembly {
    pub ring_damaged: bool,
    /// The screw's visible height above its base, pixels (head plus shaft).
    pub screw_height_px: f64,
    pub lwr: Placement,
    pub bulb_holder: Placement,
}

impl HeadlampAssembly {
    /// Everything right, the screw at its nominal 300 px.
    pub const GOOD: Self = Self {
        ring_damaged: false,
        screw_height_px: 300.0,
        lwr: Placement::Correct,
        bulb_holder: Placement::Correct,
    };
}

/// Where things are in one generated image.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadlampTruth {
    /// The housing's centre and turn on the fixture.
    pub housing_center: Point2<f64>,
    pub housing_angle_deg: f64,
    pub ring_center: Point2<f64>,
    pub screw_base_center: Point2<f64>,
    /// The LWR drive's and bulb holder's centres and turns in the image (`None` when missing).
    pub lwr: Option<(Point2<f64>, f64)>,
    pub bulb_holder: Option<(Point2<f64>, f64)>,
    /// Light gain applied to the whole image.
    pub gain: f64,
}

/// A generated image and its truth.
#[derive(Debug)]
pub struct HeadlampScene {
    pub image: Mat,
    pub truth: HeadlampTruth,
}

/// Play of the housing on its fixture and variation of the light, per image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variation {
    pub max_shift_px: f64,
    pub max_angle_deg: f64,
    pub max_gain_change: f64,
    pub noise_sigma: f64,
}

impl Variation {
    /// The workcell's: ±20 px, ±0.5°, gain ±15 %, noise σ 2 grey levels.
    pub const WORKCELL: Self = Self {
        max_shift_px: 20.0,
        max_angle_deg: 0.5,
        max_gain_change: 0.15,
        noise_sigma: 2.0,
    };
    /// The nominal image templates are cut from: no play, no light change, no noise.
    pub const NONE: Self = Self {
        max_shift_px: 0.0,
        max_angle_deg: 0.0,
        max_gain_change: 0.0,
        noise_sigma: 0.0,
    };
}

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
            let template = rovis_vision::inspect::Template {
                image: rovis_vision::inspect::checks::region(&nominal, spec.rect)?,
                source_rect: spec.rect,
            };
            Ok((spec.name.to_owned(), template))
        })
        .collect()
}

/// Above the screw base in the nominal image: where the screw stands (the screw task's region).
pub const SCREW_AREA: Rect = Rect::new(2934, 564, 140, 520);

/// The defects the workcell camera shows in turn: what is wrong, which of the paper's four
/// checks rejects it (the tasks of `deploy/tasks`), and the assembly.
const WORKCELL_DEFECTS: [(&str, &str, HeadlampAssembly); 9] = [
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

/// Which of the paper's four checks (the tasks of `deploy/tasks`) rejects a workcell assembly
/// with this label (from [`workcell_assembly`]); `None` for a good one, which all pass. A
/// defect fails exactly one check: the others look elsewhere on the housing.
pub fn rejected_by(label: &str) -> Option<&'static str> {
    WORKCELL_DEFECTS
        .iter()
        .find(|(defect, _, _)| *defect == label)
        .map(|(_, check, _)| *check)
}

/// A housing pose: housing frame to image.
#[derive(Debug, Clone, Copy)]
struct Pose {
    center: Vector2<f64>,
    rotation: Rotation2<f64>,
}

impl Pose {
    fn apply(&self, local: (f64, f64)) -> Point2<f64> {
        let moved = self.center + self.rotation * Vector2::new(local.0, local.1);
        Point2::new(moved.x, moved.y)
    }

    /// A part's pose on the housing.
    fn then(&self, local: (f64, f64), angle_deg: f64) -> Pose {
        Pose {
            center: self.apply(local).coords,
            rotation: self.rotation * Rotation2::new(-angle_deg.to_radians()),
        }
    }

    fn angle_deg(&self) -> f64 {
        -self.rotation.angle().to_degrees()
    }
}

/// Drawing with 4 fractional bits, so subpixel places are real.
const SHIFT: i32 = 4;

fn fixed(point: Point2<f64>) -> Point {
    let scale = f64::from(1 << SHIFT);
    Point::new(
        (point.x * scale).round() as i32,
        (point.y * scale).round() as i32,
    )
}

fn polygon(
    canvas: &mut Mat,
    pose: &Pose,
    corners: &[(f64, f64)],
    colour: Scalar,
) -> Result<(), VisionError> {
    let points: Vector<Point> = corners
        .iter()
        .map(|corner| fixed(pose.apply(*corner)))
        .collect();
    imgproc::fill_convex_poly(canvas, &points, colour, imgproc::LINE_AA, SHIFT)?;
    Ok(())
}

fn rectangle(
    canvas: &mut Mat,
    pose: &Pose,
    center: (f64, f64),
    size: (f64, f64),
    colour: Scalar,
) -> Result<(), VisionError> {
    let (half_w, half_h) = (size.0 / 2.0, size.1 / 2.0);
    polygon(
        canvas,
        pose,
        &[
            (center.0 - half_w, center.1 - half_h),
            (center.0 + half_w, center.1 - half_h),
            (center.0 + half_w, center.1 + half_h),
            (center.0 - half_w, center.1 + half_h),
        ],
        colour,
    )
}

fn disc(
    canvas: &mut Mat,
    pose: &Pose,
    center: (f64, f64),
    radius: f64,
    colour: Scalar,
) -> Result<(), VisionError> {
    let scale = f64::from(1 << SHIFT);
    imgproc::circle(
        canvas,
        fixed(pose.apply(center)),
        (radius * scale).round() as i32,
        colour,
        imgproc::FILLED,
        imgproc::LINE_AA,
        SHIFT,
    )?;
    Ok(())
}

const HOUSING: Scalar = Scalar::new(196.0, 200.0, 202.0, 0.0);
const DARK: Scalar = Scalar::new(52.0, 54.0, 58.0, 0.0);

/// Generates one assembly image; `seed` fixes the play, the light and the noise.
pub fn headlamp(
    assembly: &HeadlampAssembly,
    variation: &Variation,
    seed: u64,
) -> Result<HeadlampScene, VisionError> {
    let mut random = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut uniform = |limit: f64| {
        if limit > 0.0 {
            random.random_range(-limit..=limit)
        } else {
            0.0
        }
    };
    let housing = Pose {
        center: Vector2::new(
            f64::from(HEADLAMP_WIDTH) / 2.0 + uniform(variation.max_shift_px),
            f64::from(HEADLAMP_HEIGHT) / 2.0 + uniform(variation.max_shift_px),
        ),
        rotation: Rotation2::new(-uniform(variation.max_angle_deg).to_radians()),
    };
    let gain = 1.0 + uniform(variation.max_gain_change);
    let cast = [
        1.0 + uniform(0.03),
        1.0 + uniform(0.02),
        1.0 + uniform(0.03),
    ];

    // The fixture: dark metal with bolts and slots, fixed in the image.
    let mut canvas = Mat::new_rows_cols_with_default(
        HEADLAMP_HEIGHT,
        HEADLAMP_WIDTH,
        CV_8UC3,
        Scalar::new(70.0, 72.0, 75.0, 0.0),
    )?;
    super::draw_random_shapes(&mut canvas, 600, 20..140, 0x6669_7874)?;

    // The housing and its moulded texture (fixed to the housing).
    let (half_w, half_h) = (HOUSING_SIZE.0 / 2.0, HOUSING_SIZE.1 / 2.0);
    polygon(
        &mut canvas,
        &housing,
        &[
            (-half_w, -half_h),
            (half_w, -half_h),
            (half_w, half_h),
            (-half_w, half_h),
        ],
        HOUSING,
    )?;
    let mut texture = Xoshiro256PlusPlus::seed_from_u64(0x686f_7573);
    for _ in 0..260 {
        let center = (
            texture.random_range(-half_w + 60.0..half_w - 60.0),
            texture.random_range(-half_h + 60.0..half_h - 60.0),
        );
        let shade = texture.random_range(150.0..235.0);
        let size = (
            texture.random_range(20.0..120.0),
            texture.random_range(20.0..120.0),
        );
        rectangle(
            &mut canvas,
            &housing,
            center,
            size,
            Scalar::new(shade, shade + 2.0, shade + 4.0, 0.0),
        )?;
    }

    // The ring, with the maker's mark beside it (which makes the ring's template tell angle).
    let ring = RING_CENTER;
    disc(&mut canvas, &housing, ring, RING_RADIUS + 60.0, HOUSING)?;
    disc(&mut canvas, &housing, ring, RING_RADIUS, DARK)?;
    disc(
        &mut canvas,
        &housing,
        ring,
        RING_RADIUS - RING_THICKNESS,
        Scalar::new(225.0, 228.0, 230.0, 0.0),
    )?;
    if assembly.ring_damaged {
        // A chunk broken out of the ring's upper right: the housing shows through and the
        // ring's edge there is jagged.
        let bite = (ring.0 + RING_RADIUS * 0.62, ring.1 - RING_RADIUS * 0.62);
        disc(&mut canvas, &housing, bite, RING_RADIUS * 0.55, HOUSING)?;
        polygon(
            &mut canvas,
            &housing,
            &[
                (bite.0 - 40.0, bite.1 + 150.0),
                (bite.0 + 90.0, bite.1 + 120.0),
                (bite.0 + 20.0, bite.1 + 210.0),
            ],
            DARK,
        )?;
    }
    for (index, (dx, dy, size)) in [
        (380.0, -120.0, 70.0),
        (420.0, 60.0, 40.0),
        (330.0, 160.0, 55.0),
    ]
    .iter()
    .enumerate()
    {
        let mark = (ring.0 + dx, ring.1 + dy);
        if index == 1 {
            disc(&mut canvas, &housing, mark, size / 2.0, DARK)?;
        } else {
            rectangle(&mut canvas, &housing, mark, (*size, size * 0.6), DARK)?;
        }
    }

    // The screw base (a nut with a flange) and the screw above it.
    let base = SCREW_BASE_CENTER;
    rectangle(
        &mut canvas,
        &housing,
        base,
        SCREW_BASE_SIZE,
        Scalar::new(120.0, 118.0, 112.0, 0.0),
    )?;
    polygon(
        &mut canvas,
        &housing,
        &[
            (base.0 - 60.0, base.1),
            (base.0 - 30.0, base.1 - 45.0),
            (base.0 + 30.0, base.1 - 45.0),
            (base.0 + 60.0, base.1),
            (base.0 + 30.0, base.1 + 45.0),
            (base.0 - 30.0, base.1 + 45.0),
        ],
        Scalar::new(80.0, 78.0, 74.0, 0.0),
    )?;
    disc(
        &mut canvas,
        &housing,
        base,
        22.0,
        Scalar::new(30.0, 30.0, 30.0, 0.0),
    )?;
    rectangle(
        &mut canvas,
        &housing,
        (base.0 - 70.0, base.1 + 40.0),
        (30.0, 20.0),
        DARK,
    )?;
    let base_top = base.1 - SCREW_BASE_SIZE.1 / 2.0;
    let head_height = (assembly.screw_height_px * 0.2).clamp(10.0, 80.0);
    let shaft_height = (assembly.screw_height_px - head_height).max(0.0);
    let washer = 12.0;
    let steel = Scalar::new(40.0, 40.0, 44.0, 0.0);
    if shaft_height > 0.0 {
        rectangle(
            &mut canvas,
            &housing,
            (base.0, base_top - shaft_height / 2.0),
            (44.0, shaft_height),
            steel,
        )?;
    }
    rectangle(
        &mut canvas,
        &housing,
        (base.0, base_top - shaft_height - washer / 2.0),
        (70.0, washer),
        Scalar::new(245.0, 245.0, 245.0, 0.0),
    )?;
    rectangle(
        &mut canvas,
        &housing,
        (base.0, base_top - shaft_height - washer - head_height / 2.0),
        (96.0, head_height),
        steel,
    )?;

    // The LWR drive: a block with a motor, a connector and holes (asymmetric on purpose).
    let lwr = place(&housing, LWR_CENTER, assembly.lwr);
    if let Some(pose) = &lwr {
        rectangle(
            &mut canvas,
            pose,
            (0.0, 0.0),
            LWR_SIZE,
            Scalar::new(96.0, 70.0, 52.0, 0.0),
        )?;
        disc(
            &mut canvas,
            pose,
            (-110.0, -30.0),
            80.0,
            Scalar::new(40.0, 36.0, 30.0, 0.0),
        )?;
        disc(
            &mut canvas,
            pose,
            (-110.0, -30.0),
            30.0,
            Scalar::new(150.0, 150.0, 150.0, 0.0),
        )?;
        rectangle(
            &mut canvas,
            pose,
            (120.0, 80.0),
            (140.0, 70.0),
            Scalar::new(30.0, 120.0, 200.0, 0.0),
        )?;
        for (x, y) in [(170.0, -110.0), (60.0, -110.0), (-190.0, 120.0)] {
            disc(
                &mut canvas,
                pose,
                (x, y),
                16.0,
                Scalar::new(20.0, 20.0, 20.0, 0.0),
            )?;
        }
        rectangle(
            &mut canvas,
            pose,
            (40.0, 0.0),
            (30.0, 200.0),
            Scalar::new(70.0, 50.0, 36.0, 0.0),
        )?;
    }
    // The bulb holder: a black disc with three tabs, a bayonet slot and a contact.
    let bulb = place(&housing, BULB_CENTER, assembly.bulb_holder);
    if let Some(pose) = &bulb {
        for angle in [0.0f64, 120.0, 240.0] {
            let (sin, cos) = angle.to_radians().sin_cos();
            let tab = (cos * (BULB_RADIUS + 30.0), sin * (BULB_RADIUS + 30.0));
            disc(
                &mut canvas,
                pose,
                tab,
                45.0,
                Scalar::new(28.0, 28.0, 30.0, 0.0),
            )?;
        }
        disc(
            &mut canvas,
            pose,
            (0.0, 0.0),
            BULB_RADIUS,
            Scalar::new(28.0, 28.0, 30.0, 0.0),
        )?;
        disc(
            &mut canvas,
            pose,
            (0.0, 0.0),
            70.0,
            Scalar::new(170.0, 160.0, 120.0, 0.0),
        )?;
        rectangle(
            &mut canvas,
            pose,
            (0.0, -110.0),
            (40.0, 60.0),
            Scalar::new(200.0, 200.0, 200.0, 0.0),
        )?;
        disc(
            &mut canvas,
            pose,
            (90.0, 60.0),
            18.0,
            Scalar::new(60.0, 140.0, 200.0, 0.0),
        )?;
    }

    let image = expose(&canvas, gain, cast, variation.noise_sigma, seed)?;
    Ok(HeadlampScene {
        image,
        truth: HeadlampTruth {
            housing_center: Point2::from(housing.center),
            housing_angle_deg: housing.angle_deg(),
            ring_center: housing.apply(RING_CENTER),
            screw_base_center: housing.apply(SCREW_BASE_CENTER),
            lwr: lwr.map(|pose| (Point2::from(pose.center), pose.angle_deg())),
            bulb_holder: bulb.map(|pose| (Point2::from(pose.center), pose.angle_deg())),
            gain,
        },
    })
}

/// A part's pose from its placement; `None` when it is missing.
fn place(housing: &Pose, nominal: (f64, f64), placement: Placement) -> Option<Pose> {
    match placement {
        Placement::Correct => Some(housing.then(nominal, 0.0)),
        Placement::Displaced(dx, dy) => Some(housing.then((nominal.0 + dx, nominal.1 + dy), 0.0)),
        Placement::Rotated(angle) => Some(housing.then(nominal, angle)),
        Placement::Missing => None,
    }
}

/// The light: per-channel gain (with a slight cast), then Gaussian noise, rounded to 8 bits.
fn expose(
    canvas: &Mat,
    gain: f64,
    cast: [f64; 3],
    noise_sigma: f64,
    seed: u64,
) -> Result<Mat, VisionError> {
    let mut lit = Mat::default();
    opencv::core::multiply(
        canvas,
        &Scalar::new(gain * cast[0], gain * cast[1], gain * cast[2], 0.0),
        &mut lit,
        1.0,
        -1,
    )?;
    if noise_sigma <= 0.0 {
        return Ok(lit);
    }
    // Noise rows from a seeded generator: OpenCV's own RNG is global state.
    let normal = Normal::new(0.0, noise_sigma).map_err(|error| VisionError::UnsupportedImage {
        reason: format!("noise: {error}"),
    })?;
    let mut random = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x006e_6f69_7365);
    let size = Size::new(lit.cols(), lit.rows());
    let bytes = lit.data_bytes_mut()?;
    // A table of noise values reused with a random offset per row keeps 14 MP fast.
    let table: Vec<i16> = (0..65_536)
        .map(|_| normal.sample(&mut random).round() as i16)
        .collect();
    let row_bytes = (size.width * 3) as usize;
    for row in bytes.chunks_mut(row_bytes) {
        let offset = random.random_range(0..table.len());
        for (index, value) in row.iter_mut().enumerate() {
            let noise = table[(offset + index) % table.len()];
            *value = (i16::from(*value) + noise).clamp(0, 255) as u8;
        }
    }
    Ok(lit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_image_and_the_truth_follows_the_play() {
        let good = HeadlampAssembly::GOOD;
        let first = headlamp(&good, &Variation::WORKCELL, 5).unwrap();
        let again = headlamp(&good, &Variation::WORKCELL, 5).unwrap();
        assert_eq!(
            first.image.data_bytes().unwrap(),
            again.image.data_bytes().unwrap()
        );
        assert_eq!(first.truth, again.truth);
        let other = headlamp(&good, &Variation::WORKCELL, 6).unwrap();
        assert_ne!(first.truth.housing_center, other.truth.housing_center);
        let truth = &first.truth;
        assert!((truth.housing_center.x - 2304.0).abs() <= 20.0);
        assert!(truth.housing_angle_deg.abs() <= 0.5);
        assert!((0.85..=1.15).contains(&truth.gain));
        // The ring keeps its place on the housing: its offset turns with the housing.
        let offset = truth.ring_center - truth.housing_center;
        assert!((offset.norm() - RING_CENTER.0.hypot(RING_CENTER.1)).abs() < 1e-6);
    }

    #[test]
    fn the_workcell_cycle_shows_every_defect_between_good_assemblies() {
        let shown: Vec<_> = (0..18).map(|index| workcell_assembly(index, 1)).collect();
        for (index, (assembly, label)) in shown.iter().enumerate() {
            assert_eq!(index % 2 == 0, *label == "good", "{index}: {label}");
            assert_eq!(*label == "good", *assembly == HeadlampAssembly::GOOD);
        }
        let defects: std::collections::BTreeSet<_> =
            shown.iter().map(|(_, label)| *label).collect();
        assert_eq!(defects.len(), WORKCELL_DEFECTS.len() + 1);
        assert_eq!(workcell_assembly(18, 1), shown[0]);
        // Each defect has the check that rejects it; the four checks all have one.
        let checks: std::collections::BTreeSet<_> = WORKCELL_DEFECTS
            .iter()
            .map(|(label, _, _)| rejected_by(label).unwrap())
            .collect();
        assert_eq!(checks.len(), 4, "{checks:?}");
        assert_eq!(rejected_by("good"), None);
        // Three good ones per defect.
        let labels: Vec<_> = (0..8).map(|index| workcell_assembly(index, 3).1).collect();
        assert_eq!(labels[..3], ["good"; 3]);
        assert_eq!(labels[3], WORKCELL_DEFECTS[0].0);
        assert_eq!(labels[7], WORKCELL_DEFECTS[1].0);
    }

    #[test]
    fn the_templates_frame_their_parts_in_the_nominal_image() {
        let center = |rect: Rect| {
            (
                f64::from(rect.x) + f64::from(rect.width) / 2.0 - 2304.0,
                f64::from(rect.y) + f64::from(rect.height) / 2.0 - 1644.0,
            )
        };
        let parts = [SCREW_BASE_CENTER, LWR_CENTER, BULB_CENTER];
        for (spec, part) in TEMPLATES[1..].iter().zip(parts) {
            let (x, y) = center(spec.rect);
            assert!(
                (x - part.0).abs() <= 1.0 && (y - part.1).abs() <= 1.0,
                "{}",
                spec.name
            );
        }
        // The ring's template also holds the maker's mark to its right.
        let (x, y) = center(TEMPLATES[0].rect);
        assert!(x > RING_CENTER.0 && (y - RING_CENTER.1).abs() <= 1.0);
        // The screw stands inside its area, right above the base.
        let area = SCREW_AREA;
        let base = TEMPLATES[1].rect;
        assert_eq!(area.y + area.height, base.y + 10);
        assert!(area.x > base.x && area.x + area.width < base.x + base.width);
    }

    #[test]
    fn the_nominal_image_has_everything_where_the_constants_say() {
        let scene = headlamp(&HeadlampAssembly::GOOD, &Variation::NONE, 1).unwrap();
        let truth = &scene.truth;
        assert_eq!(truth.housing_center, Point2::new(2304.0, 1644.0));
        assert_eq!(truth.housing_angle_deg, 0.0);
        assert_eq!(
            truth.lwr,
            Some((
                Point2::new(2304.0 + LWR_CENTER.0, 1644.0 + LWR_CENTER.1),
                0.0
            ))
        );
        // The ring's dark band is where its radius says.
        let (x, y) = (
            (truth.ring_center.x + RING_RADIUS - RING_THICKNESS / 2.0) as i32,
            truth.ring_center.y as i32,
        );
        let pixel = scene.image.at_2d::<opencv::core::Vec3b>(y, x).unwrap();
        assert!(pixel[0] < 80, "{pixel:?}");

        let moved = HeadlampAssembly {
            lwr: Placement::Displaced(30.0, -20.0),
            bulb_holder: Placement::Missing,
            ..HeadlampAssembly::GOOD
        };
        let scene = headlamp(&moved, &Variation::NONE, 1).unwrap();
        let (center, angle) = scene.truth.lwr.unwrap();
        assert_eq!(
            center,
            Point2::new(2304.0 + LWR_CENTER.0 + 30.0, 1644.0 + LWR_CENTER.1 - 20.0)
        );
        assert_eq!(angle, 0.0);
        assert_eq!(scene.truth.bulb_holder, None);
        let turned = HeadlampAssembly {
            lwr: Placement::Rotated(6.0),
            ..HeadlampAssembly::GOOD
        };
        let (_, angle) = headlamp(&turned, &Variation::NONE, 1)
            .unwrap()
            .truth
            .lwr
            .unwrap();
        assert!((angle - 6.0).abs() < 1e-9);
    }
}
