//! Where the fridge's objects stand: the fixed layout every figure before seeded layouts was
//! measured on, or one drawn from a seed within the ranges a real FRIEND fridge shows.
//!
//! Seeded layouts exist so that a method is judged on scenes it was not tuned on: the
//! illumination experiment tunes on [`TUNING_LAYOUTS`] and reports on [`EVALUATION_LAYOUTS`],
//! and nothing is ever tuned on the latter.

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::Reflectance;
use rovis_vision::segment::hue_distance;

/// The layouts a method may be tuned on.
pub const TUNING_LAYOUTS: [u64; 5] = [1, 2, 3, 4, 5];
/// The layouts figures are reported on; never tuned on.
pub const EVALUATION_LAYOUTS: [u64; 5] = [1001, 1002, 1003, 1004, 1005];
/// The varied layouts ([`Layout::varied`]) a method may be tuned on.
pub const VARIED_TUNING_LAYOUTS: std::ops::RangeInclusive<u64> = 1..=30;
/// The varied layouts figures are reported on; never tuned on.
pub const VARIED_EVALUATION_LAYOUTS: std::ops::RangeInclusive<u64> = 1001..=1030;

/// A bottle or a glass standing on the shelf.
#[derive(Debug, Clone, PartialEq)]
pub struct Standing {
    pub name: &'static str,
    /// Centre of its base on the shelf, head frame (metres).
    pub x: f64,
    pub z: f64,
    pub height: f64,
    /// A bottle's body radius; a glass's radius at its base.
    pub radius: f64,
    /// A glass's radius at its rim (a tumbler widens upwards); `None` for a bottle.
    pub rim_radius: Option<f64>,
    /// A bottle's neck radius (metres).
    pub neck_radius: f64,
    /// Where a bottle's shoulder begins, as a share of its height (the neck follows at 0.22
    /// more).
    pub shoulder: f64,
    pub colour: Reflectance,
}

/// The meal tray on the lower compartment's floor, with its handle along the front edge.
#[derive(Debug, Clone, PartialEq)]
pub struct Tray {
    /// Middle of the tray's front edge, head frame (metres).
    pub front_x: f64,
    pub front_z: f64,
    /// Turn about the vertical, degrees (positive turns the right end away from the camera).
    pub yaw_deg: f64,
    /// From the floor to the tray's top (metres).
    pub height: f64,
    /// The tray's top, back and sides.
    pub body_colour: Reflectance,
    /// The front face the handle is mounted on: often a bright moulding on a darker tray.
    pub face_colour: Reflectance,
    pub handle_length: f64,
    /// The bar's radius (metres).
    pub handle_radius: f64,
    pub handle_colour: Reflectance,
    pub mount: Mount,
}

/// Where a tray's handle is, relative to the tray: what it is seen against depends on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mount {
    /// Above the tray's top, `clearance` between the bar and the top, `setback` behind the
    /// front edge (metres): seen against the tray's top and what lies beyond.
    Above { clearance: f64, setback: f64 },
    /// In front of the tray's front face, `gap` between the bar and the face (0: touching),
    /// its axis `height` above the floor (metres): seen against that face.
    Front { gap: f64, height: f64 },
}

/// Everything that moves between layouts.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// `None` for the fixed layout.
    pub seed: Option<u64>,
    pub standing: Vec<Standing>,
    pub tray: Tray,
    pub shading: Shading,
}

/// How the round objects (bottles, glasses, the handle's bar) are lit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shading {
    /// One colour all over: the idealisation every figure before the varied layouts was
    /// measured on.
    Uniform,
    /// By the surface's normal, as a real light does: a bar brighter on top than below, its
    /// end faces darker than its side, a bottle darker at its rims than in front.
    ByNormal,
}

/// Saturated colours a drink or a handle comes in, as linear reflectance (blue, green, red),
/// each with the hue the neighbour rule compares. Those hues are estimates written by hand: the
/// exact OpenCV hues under neutral light (`hue_of`, as the ground truth reports them) differ by
/// up to 6 steps (red is 4, not 177; purple 146, not 152). They stay, because they decide which
/// draws pass and so define the published tuning and evaluation layouts; whoever regenerates
/// the layouts (and the README's figures) should derive them instead.
const PALETTE: [(Reflectance, u8); 7] = [
    (Reflectance::new(0.08, 0.42, 0.10), 60),  // green
    (Reflectance::new(0.05, 0.08, 0.55), 177), // red
    (Reflectance::new(0.55, 0.22, 0.04), 106), // blue
    (Reflectance::new(0.04, 0.40, 0.50), 27),  // yellow
    (Reflectance::new(0.03, 0.18, 0.60), 12),  // orange
    (Reflectance::new(0.42, 0.06, 0.36), 152), // purple
    (Reflectance::new(0.40, 0.36, 0.04), 92),  // teal
];

/// Hue steps (of 180) that objects next to each other differ by at least, so that neither's
/// interval takes the other in.
const MIN_NEIGHBOUR_HUE_STEPS: u8 = 30;
/// Pixels kept between an object and the image's side edges.
const EDGE_MARGIN_PX: f64 = 60.0;
/// Image gap kept between objects that are not meant to overlap, pixels.
const GAP_PX: f64 = 24.0;

/// The neck and shoulder of every bottle before the varied layouts.
const NECK_RADIUS: f64 = 0.012;
const SHOULDER: f64 = 0.60;

/// The tray of the scene's first version, and a neutral a seeded tray may come in.
const TRAY_GREY: Reflectance = Reflectance::new(0.42, 0.42, 0.40);

/// Neutral colours a tray's body or face comes in (no hue for the handle's interval to take
/// in): white, light and dark grey, beige, near black.
const TRAY_NEUTRALS: [Reflectance; 5] = [
    Reflectance::new(0.74, 0.76, 0.76),
    TRAY_GREY,
    Reflectance::new(0.12, 0.12, 0.12),
    Reflectance::new(0.52, 0.62, 0.68),
    Reflectance::new(0.05, 0.05, 0.05),
];

impl Tray {
    /// The grey tray of the layouts before the varied ones, 4 cm high, with an 11 mm bar 24 mm
    /// above its top and 15 mm behind its front edge.
    fn plain(
        front_x: f64,
        front_z: f64,
        yaw_deg: f64,
        handle_length: f64,
        handle_colour: Reflectance,
    ) -> Self {
        Self {
            front_x,
            front_z,
            yaw_deg,
            height: 0.04,
            body_colour: TRAY_GREY,
            face_colour: TRAY_GREY,
            handle_length,
            handle_radius: 0.011,
            handle_colour,
            mount: Mount::Above {
                clearance: 0.024,
                setback: 0.015,
            },
        }
    }

    /// This tray with its handle's radius and mounting and the tray's height and colours
    /// drawn from `seed`, on a stream of their own so that nothing else of the layout moves.
    fn varied(&self, seed: u64) -> Self {
        let mut random = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x7472_6179_6861_6e64);
        let handle_radius = random.random_range(0.005..0.012);
        let in_front = random.random_bool(2.0 / 3.0);
        // A handle in front of the face needs a face behind all of it.
        let lowest: f64 = if in_front {
            2.0 * handle_radius + 0.02
        } else {
            0.03
        };
        let height = random.random_range(lowest..0.08);
        let mount = if in_front {
            let margin = 0.003 + handle_radius;
            Mount::Front {
                gap: random.random_range(0.0..0.02),
                height: random.random_range(margin..height - margin),
            }
        } else {
            Mount::Above {
                clearance: random.random_range(0.0..0.02),
                setback: random.random_range(0.005..0.03),
            }
        };
        let body_colour = TRAY_NEUTRALS[random.random_range(0..TRAY_NEUTRALS.len())];
        let face_colour = if random.random_bool(0.5) {
            TRAY_NEUTRALS[0]
        } else {
            body_colour
        };
        Self {
            height,
            body_colour,
            face_colour,
            handle_radius,
            mount,
            ..self.clone()
        }
    }
}

impl Layout {
    /// The layout of the scene's first version: a green and a red bottle on the shelf and the
    /// blue-handled tray straight in front.
    pub fn fixed() -> Self {
        Self {
            seed: None,
            standing: vec![
                Standing {
                    name: "green_bottle",
                    x: -0.13,
                    z: 1.00,
                    height: 0.26,
                    radius: 0.036,
                    rim_radius: None,
                    neck_radius: NECK_RADIUS,
                    shoulder: SHOULDER,
                    colour: PALETTE[0].0,
                },
                Standing {
                    name: "red_bottle",
                    x: 0.11,
                    z: 1.06,
                    height: 0.23,
                    radius: 0.034,
                    rim_radius: None,
                    neck_radius: NECK_RADIUS,
                    shoulder: SHOULDER,
                    colour: PALETTE[1].0,
                },
            ],
            tray: Tray::plain(0.0, 0.75, 0.0, 0.20, PALETTE[2].0),
            shading: Shading::Uniform,
        }
    }

    /// Two bottles and a glass on the shelf, the tray below, all placed, sized, turned and
    /// coloured from `seed`. Every other seed (the odd ones) puts one bottle partly behind
    /// another, hiding 15–30 % of its width in the left view but not its neck.
    pub fn seeded(seed: u64) -> Self {
        let mut random = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x6C61_796F_7574);
        let occluded = seed % 2 == 1;
        loop {
            if let Some(layout) = Self::draw(&mut random, seed, occluded) {
                return layout;
            }
        }
    }

    /// [`Layout::seeded`]'s objects where they stand there, the bottles' necks (8–14 mm
    /// radius) and shoulders (from 55 to 70 % of the height) varied and half of them in tinted
    /// glass, the tray varied as real trays vary (the handle's radius 5–12 mm, above the tray or in front of its face with a
    /// 0–20 mm gap, the tray 3–8 cm high, its body and face in neutral colours from white to
    /// near black, often a bright face on a darker tray) and every round object lit by its
    /// surface's normal. Made to find out where the bar's model generalises and where not:
    /// handles unlike the seeded layouts' came out millimetres too near on scenes from another
    /// renderer (issue 37).
    pub fn varied(seed: u64) -> Self {
        let mut layout = Self::seeded(seed);
        let mut random = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x626f_7474_6c65);
        for bottle in layout
            .standing
            .iter_mut()
            .filter(|standing| standing.rim_radius.is_none())
        {
            bottle.neck_radius = random.random_range(0.008..0.014);
            bottle.shoulder = random.random_range(0.55..0.70);
            if random.random_bool(0.5) {
                bottle.colour = tinted_glass(bottle.colour);
            }
        }
        layout.tray = layout.tray.varied(seed);
        layout.shading = Shading::ByNormal;
        layout
    }

    /// One attempt; `None` when the draw breaks a rule (objects too close in the image,
    /// colours too alike), and the caller draws again.
    fn draw(random: &mut Xoshiro256PlusPlus, seed: u64, occluded: bool) -> Option<Self> {
        let mut colours: Vec<usize> = (0..PALETTE.len()).collect();
        // Fisher-Yates written out rather than `SliceRandom::shuffle`, whose draws may change
        // with rand's version: the layouts of a seed must not.
        for index in (1..colours.len()).rev() {
            colours.swap(index, random.random_range(0..=index));
        }
        let bottle = |random: &mut Xoshiro256PlusPlus, name, colour: usize| Standing {
            name,
            x: random.random_range(-0.22..0.22),
            z: random.random_range(0.88..1.15),
            height: random.random_range(0.20..0.28),
            radius: random.random_range(0.030..0.040),
            rim_radius: None,
            neck_radius: NECK_RADIUS,
            shoulder: SHOULDER,
            colour: PALETTE[colour].0,
        };
        let first = bottle(random, "bottle_1", colours[0]);
        let mut second = bottle(random, "bottle_2", colours[1]);
        if occluded {
            // Nearer and to one side, so that its silhouette covers a strip of the
            // first's body below the neck: in the left image the first's half width h1 and the
            // second's h2 overlap by a fraction q of the first's width when their centres lie
            // h1 + h2 - 2 q h1 apart.
            second.z = first.z - random.random_range(0.10..0.16);
            let (h1, h2) = (first.radius / first.z, second.radius / second.z);
            let q = random.random_range(0.15..0.30);
            let side = if random.random_bool(0.5) { 1.0 } else { -1.0 };
            second.x = (first.x / first.z + side * (h1 + h2 - 2.0 * q * h1)) * second.z;
        }
        let glass_radius = random.random_range(0.026..0.031);
        let glass = Standing {
            name: "glass",
            x: random.random_range(-0.22..0.22),
            z: random.random_range(0.80..1.10),
            height: random.random_range(0.09..0.12),
            radius: glass_radius,
            rim_radius: Some(glass_radius * random.random_range(1.15..1.3)),
            neck_radius: NECK_RADIUS,
            shoulder: SHOULDER,
            colour: PALETTE[colours[2]].0,
        };
        // Drawn in this order: the layouts of a seed must not move.
        let front_x = random.random_range(-0.06..0.06);
        let front_z = random.random_range(0.70..0.80);
        let yaw_deg = random.random_range(-10.0..10.0);
        let handle_length = random.random_range(0.16..0.22);
        let tray = Tray::plain(
            front_x,
            front_z,
            yaw_deg,
            handle_length,
            PALETTE[colours[3]].0,
        );
        let standing = vec![first, second, glass];
        // Image extents in both eyes of the default rig at the default pose (x only: rows are
        // never the problem on the shelf), and the occlusion's overlap.
        let rig = super::StereoRig::default();
        let (focal_px, half_width_px) = (rig.focal_px, f64::from(rig.width) / 2.0);
        let extent = |object: &Standing, eye_x: f64| {
            let radius = object
                .rim_radius
                .unwrap_or(object.radius)
                .max(object.radius);
            let centre = (object.x - eye_x) / object.z * focal_px;
            let half = radius / (object.z - radius) * focal_px;
            (centre - half, centre + half)
        };
        for eye_x in [0.0, rig.baseline_m] {
            for (index, a) in standing.iter().enumerate() {
                let (low, high) = extent(a, eye_x);
                if low < -half_width_px + EDGE_MARGIN_PX || high > half_width_px - EDGE_MARGIN_PX {
                    return None;
                }
                for b in &standing[index + 1..] {
                    let (other_low, other_high) = extent(b, eye_x);
                    let overlap = high.min(other_high) - low.max(other_low);
                    let pair = [a.name, b.name];
                    if occluded && pair == ["bottle_1", "bottle_2"] {
                        let fraction = overlap / (high - low);
                        if !(0.05..=0.45).contains(&fraction) {
                            return None;
                        }
                    } else if overlap > -GAP_PX {
                        return None;
                    }
                }
            }
        }
        let hues: Vec<u8> = colours[..3].iter().map(|index| PALETTE[*index].1).collect();
        let apart = |a: u8, b: u8| hue_distance(a, b) >= MIN_NEIGHBOUR_HUE_STEPS;
        if !(apart(hues[0], hues[1]) && apart(hues[0], hues[2]) && apart(hues[1], hues[2])) {
            return None;
        }
        Some(Self {
            seed: Some(seed),
            standing,
            tray,
            shading: Shading::Uniform,
        })
    }
}

/// A bottle of tinted glass in `colour`'s hue: darker and duller than a painted one (half the
/// reflectance, with a little grey).
fn tinted_glass(colour: Reflectance) -> Reflectance {
    let tint = |channel: f64| channel * 0.5 + 0.03;
    Reflectance::new(tint(colour.blue), tint(colour.green), tint(colour.red))
}
