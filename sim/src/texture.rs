//! Seeded textures for synthetic scenes: coloured shapes of many sizes, which give SIFT and
//! correlation something to hold on to at every scale.

use std::ops::Range;

use opencv::core::{Mat, Point, Scalar, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use rovis_vision::VisionError;

/// Draws `count` filled circles, rectangles and triangles of random colours, with sizes in
/// `sizes` (pixels), at random places at least 20 px inside `canvas`'s border. The same seed
/// always draws the same shapes.
pub fn draw_random_shapes(
    canvas: &mut Mat,
    count: usize,
    sizes: Range<i32>,
    seed: u64,
) -> Result<(), VisionError> {
    let (width, height) = (canvas.cols(), canvas.rows());
    if width <= 40 || height <= 40 || sizes.is_empty() || sizes.start < 1 {
        return Err(VisionError::UnsupportedImage {
            reason: format!(
                "shapes need a canvas over 40x40 px and a size range of at least 1 px ({width}x{height}, {sizes:?})"
            ),
        });
    }
    let mut random = Xoshiro256PlusPlus::seed_from_u64(seed);
    for _ in 0..count {
        let colour = Scalar::new(
            f64::from(random.random_range(0..=230u8)),
            f64::from(random.random_range(0..=230u8)),
            f64::from(random.random_range(0..=230u8)),
            0.0,
        );
        let centre = Point::new(
            random.random_range(20..width - 20),
            random.random_range(20..height - 20),
        );
        let size = random.random_range(sizes.clone());
        match random.random_range(0..3) {
            0 => imgproc::circle(
                canvas,
                centre,
                size / 2,
                colour,
                imgproc::FILLED,
                imgproc::LINE_AA,
                0,
            )?,
            1 => {
                let aspect = random.random_range(0.4..2.5);
                let (half_w, half_h) = (size / 2, ((f64::from(size) * aspect) / 2.0) as i32);
                imgproc::rectangle_points(
                    canvas,
                    Point::new(centre.x - half_w, centre.y - half_h),
                    Point::new(centre.x + half_w, centre.y + half_h),
                    colour,
                    imgproc::FILLED,
                    imgproc::LINE_8,
                    0,
                )?;
            }
            _ => {
                let corner = |random: &mut Xoshiro256PlusPlus| {
                    Point::new(
                        centre.x + random.random_range(-size..=size),
                        centre.y + random.random_range(-size..=size),
                    )
                };
                let triangle: Vector<Point> = (0..3).map(|_| corner(&mut random)).collect();
                imgproc::fill_convex_poly(canvas, &triangle, colour, imgproc::LINE_AA, 0)?;
            }
        }
    }
    Ok(())
}
