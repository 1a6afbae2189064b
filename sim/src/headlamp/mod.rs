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
use opencv::core::{CV_8UC3, Mat, Scalar};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use rovis_vision::VisionError;

mod draw;
mod workcell;

use draw::{Pose, disc, expose, place, polygon, rectangle};
pub use workcell::{
    SCREW_AREA, TEMPLATES, TemplateSpec, rejected_by, workcell_assembly, workcell_frame,
    workcell_templates,
};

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

#[cfg(test)]
mod tests;
