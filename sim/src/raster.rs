//! Rasterises the scene's primitives for one eye into a linear reflectance image, supersampled
//! and then area-averaged so that edges are anti-aliased and subpixel geometry is real.

use nalgebra::{Matrix3, Vector3};
use opencv::core::{
    BORDER_CONSTANT, CV_8UC1, CV_32FC3, DECOMP_LU, Mat, Point, Point2f, Rect, Scalar, Size, Vector,
};
use opencv::imgproc;
use opencv::prelude::*;

use super::Reflectance;
use super::layout::Shading;
use super::scene::{Primitive, Scene};
use rovis_vision::VisionError;
use rovis_vision::stereo::camera_model::PinholeIntrinsics;

/// Points closer than this to an eye are clipped away (metres).
const NEAR_PLANE_M: f64 = 0.02;
/// Fractional bits of polygon vertices handed to OpenCV's fill (its maximum is 16).
const SUBPIXEL_BITS: i32 = 8;
/// Diffuse shading of flat faces: light from above and in front, plus ambient light.
const AMBIENT: f64 = 0.55;
const DIFFUSE: f64 = 0.45;
/// The one shade of a round object under [`Shading::Uniform`].
const UNIFORM_SHADE: f64 = 0.92;

/// Where an eye is: points p of the head frame are `rotation * (p - centre)` in the eye's frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EyePose {
    pub rotation: Matrix3<f64>,
    pub centre: Vector3<f64>,
}

impl EyePose {
    pub(crate) fn to_eye(self, point: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * (point - self.centre)
    }
}

/// Renders `scene` as seen by an eye, returning linear reflectance (CV_32FC3, B G R) at the
/// eye's resolution, each pixel the mean of `supersampling`² samples.
pub(crate) fn render_reflectance(
    scene: &Scene,
    eye: &PinholeIntrinsics,
    pose: &EyePose,
    supersampling: u32,
) -> Result<Mat, VisionError> {
    let scale = supersampling.max(1) as i32;
    let (width, height) = (eye.width as i32, eye.height as i32);
    let mut canvas = Mat::new_rows_cols_with_default(
        height * scale,
        width * scale,
        CV_32FC3,
        color(scene.background, 1.0),
    )?;
    let rasteriser = Rasteriser {
        eye,
        pose,
        shading: scene.shading,
        scale: f64::from(scale),
    };
    for layer in &scene.layers {
        let mut ordered: Vec<&Primitive> = layer.iter().collect();
        let distance = |primitive: &Primitive| pose.to_eye(&primitive.centroid()).norm();
        ordered.sort_by(|a, b| distance(b).total_cmp(&distance(a)));
        for primitive in ordered {
            rasteriser.draw(&mut canvas, primitive)?;
        }
    }
    if scale == 1 {
        return Ok(canvas);
    }
    let mut averaged = Mat::default();
    imgproc::resize(
        &canvas,
        &mut averaged,
        Size::new(width, height),
        0.0,
        0.0,
        imgproc::INTER_AREA,
    )?;
    Ok(averaged)
}

fn color(reflectance: Reflectance, shade: f64) -> Scalar {
    Scalar::new(
        reflectance.blue * shade,
        reflectance.green * shade,
        reflectance.red * shade,
        0.0,
    )
}

struct Rasteriser<'a> {
    eye: &'a PinholeIntrinsics,
    pose: &'a EyePose,
    shading: Shading,
    scale: f64,
}

impl Rasteriser<'_> {
    fn draw(&self, canvas: &mut Mat, primitive: &Primitive) -> Result<(), VisionError> {
        match primitive {
            Primitive::Face {
                corners,
                normal,
                reflectance,
            } => {
                let in_eye: Vec<Vector3<f64>> = corners
                    .iter()
                    .map(|corner| self.pose.to_eye(corner))
                    .collect();
                let Some(first) = in_eye.first() else {
                    return Ok(());
                };
                let normal_in_eye = self.pose.rotation * normal;
                if normal_in_eye.dot(&-first) <= 0.0 {
                    return Ok(());
                }
                let clipped = clip_to_near_plane(&in_eye);
                if clipped.len() < 3 {
                    return Ok(());
                }
                let shade = face_shade(normal);
                let polygon: Option<Vector<Point>> = clipped
                    .iter()
                    .map(|point| self.to_fixed_point(point))
                    .collect();
                if let Some(polygon) = polygon {
                    imgproc::fill_convex_poly(
                        canvas,
                        &polygon,
                        color(*reflectance, shade),
                        imgproc::LINE_8,
                        SUBPIXEL_BITS,
                    )?;
                }
            }
            Primitive::Texture {
                corners,
                normal,
                image,
            } => self.draw_texture(canvas, corners, normal, image)?,
            Primitive::Revolution {
                base,
                axis,
                profile,
                reflectance,
            } => self.draw_revolution(canvas, primitive, base, axis, profile, *reflectance)?,
        }
        Ok(())
    }

    /// A solid of revolution. Its silhouette (the union of the hulls of consecutive rings) is
    /// filled with one shade; lit [`Shading::ByNormal`], that is the shade of the end facing the
    /// eye, and each facet of its side that faces the eye is then painted over it, far ones
    /// first: what the side does not cover is an end.
    fn draw_revolution(
        &self,
        canvas: &mut Mat,
        primitive: &Primitive,
        base: &Vector3<f64>,
        axis: &Vector3<f64>,
        profile: &[(f64, f64)],
        reflectance: Reflectance,
    ) -> Result<(), VisionError> {
        let rings = primitive.rings();
        let projected: Option<Vec<Vec<Point>>> = rings
            .iter()
            .map(|ring| ring.iter().map(|point| self.fine_point(point)).collect())
            .collect();
        // A solid that reaches behind the eye is not drawn: the scene never puts one there.
        let Some(projected) = projected else {
            return Ok(());
        };
        let Some(last) = profile.last() else {
            return Ok(());
        };
        let facing = |point: &Vector3<f64>, normal: &Vector3<f64>| {
            (self.pose.centre - point).dot(normal) > 0.0
        };
        let top = base + axis * last.0;
        let end_shade = match self.shading {
            Shading::Uniform => UNIFORM_SHADE,
            Shading::ByNormal if facing(&top, axis) => face_shade(axis),
            Shading::ByNormal => face_shade(&-axis),
        };
        for pair in projected.windows(2) {
            let points: Vector<Point> = pair[0].iter().chain(pair[1].iter()).copied().collect();
            let mut hull = Vector::<Point>::new();
            imgproc::convex_hull(&points, &mut hull, false, true)?;
            imgproc::fill_convex_poly(
                canvas,
                &hull,
                color(reflectance, end_shade),
                imgproc::LINE_8,
                SUBPIXEL_BITS,
            )?;
        }
        if self.shading == Shading::Uniform {
            return Ok(());
        }
        let mut facets: Vec<(f64, [Point; 4], f64)> = Vec::new();
        for (ring, segment) in profile.windows(2).enumerate() {
            let (along, outward) = (segment[1].0 - segment[0].0, segment[1].1 - segment[0].1);
            let count = rings[ring].len();
            for k in 0..count {
                let next = (k + 1) % count;
                let corners = [
                    rings[ring][k],
                    rings[ring][next],
                    rings[ring + 1][next],
                    rings[ring + 1][k],
                ];
                let centre = corners.iter().sum::<Vector3<f64>>() / 4.0;
                let on_axis = base + axis * axis.dot(&(centre - base));
                let radial = (centre - on_axis).normalize();
                let normal = (radial * along - axis * outward).normalize();
                if !facing(&centre, &normal) {
                    continue;
                }
                let fine = [
                    projected[ring][k],
                    projected[ring][next],
                    projected[ring + 1][next],
                    projected[ring + 1][k],
                ];
                facets.push((self.pose.to_eye(&centre).norm(), fine, face_shade(&normal)));
            }
        }
        facets.sort_by(|a, b| b.0.total_cmp(&a.0));
        for (_, corners, shade) in facets {
            let polygon: Vector<Point> = corners.into_iter().collect();
            imgproc::fill_convex_poly(
                canvas,
                &polygon,
                color(reflectance, shade),
                imgproc::LINE_8,
                SUBPIXEL_BITS,
            )?;
        }
        Ok(())
    }

    /// A point of the head frame on the supersampled canvas; `None` behind the near plane.
    fn fine_point(&self, point: &Vector3<f64>) -> Option<Point> {
        let in_eye = self.pose.to_eye(point);
        if in_eye.z < NEAR_PLANE_M {
            None
        } else {
            self.to_fixed_point(&in_eye)
        }
    }

    /// Warps a texture onto the canvas through the homography its corners' projections define
    /// (exact for a plane seen through a distortion-free pinhole), inside their quad only.
    fn draw_texture(
        &self,
        canvas: &mut Mat,
        corners: &[Vector3<f64>; 4],
        normal: &Vector3<f64>,
        image: &Mat,
    ) -> Result<(), VisionError> {
        let in_eye = corners.map(|corner| self.pose.to_eye(&corner));
        if (self.pose.rotation * normal).dot(&-in_eye[0]) <= 0.0
            || in_eye.iter().any(|point| point.z < NEAR_PLANE_M)
        {
            return Ok(());
        }
        let mut projected = [Point2f::default(); 4];
        for (target, point) in projected.iter_mut().zip(&in_eye) {
            let Some(pixel) = self.eye.project(point) else {
                return Ok(());
            };
            let fine = |coordinate: f64| ((coordinate + 0.5) * self.scale - 0.5) as f32;
            *target = Point2f::new(fine(pixel.x), fine(pixel.y));
        }
        let (right, bottom) = (image.cols() as f32 - 0.5, image.rows() as f32 - 0.5);
        let source = [
            Point2f::new(-0.5, -0.5),
            Point2f::new(right, -0.5),
            Point2f::new(right, bottom),
            Point2f::new(-0.5, bottom),
        ];
        let bounds = Rect::new(0, 0, canvas.cols(), canvas.rows());
        let (mut min_x, mut min_y, mut max_x, mut max_y) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        for point in &projected {
            min_x = min_x.min(point.x);
            min_y = min_y.min(point.y);
            max_x = max_x.max(point.x);
            max_y = max_y.max(point.y);
        }
        let limit = (bounds.width.max(bounds.height) * 4) as f32;
        if min_x < -limit || min_y < -limit || max_x > limit || max_y > limit {
            return Ok(());
        }
        let quad = Rect::new(
            min_x.floor() as i32,
            min_y.floor() as i32,
            (max_x.ceil() - min_x.floor()) as i32 + 1,
            (max_y.ceil() - min_y.floor()) as i32 + 1,
        ) & bounds;
        if quad.width <= 0 || quad.height <= 0 {
            return Ok(());
        }
        let shifted =
            projected.map(|point| Point2f::new(point.x - quad.x as f32, point.y - quad.y as f32));
        let homography = imgproc::get_perspective_transform_slice(source, shifted, DECOMP_LU)?;
        let mut shaded = Mat::default();
        image.convert_to(&mut shaded, CV_32FC3, face_shade(normal), 0.0)?;
        let mut patch = Mat::default();
        imgproc::warp_perspective(
            &shaded,
            &mut patch,
            &homography,
            quad.size(),
            imgproc::INTER_LINEAR,
            BORDER_CONSTANT,
            Scalar::default(),
        )?;
        let mut mask = Mat::zeros(quad.height, quad.width, CV_8UC1)?.to_mat()?;
        let outline: Vector<Point> = shifted
            .iter()
            .map(|point| {
                let fixed =
                    |value: f32| (f64::from(value) * f64::from(1 << SUBPIXEL_BITS)).round() as i32;
                Point::new(fixed(point.x), fixed(point.y))
            })
            .collect();
        imgproc::fill_convex_poly(
            &mut mask,
            &outline,
            Scalar::all(255.0),
            imgproc::LINE_8,
            SUBPIXEL_BITS,
        )?;
        let mut target = Mat::roi_mut(canvas, quad)?;
        patch.copy_to_masked(&mut target, &mask)?;
        Ok(())
    }

    /// Projects a point of the eye's frame to fixed-point coordinates of the supersampled canvas.
    /// Sample k of the fine grid sits at output coordinate (k + 0.5) / s - 0.5, so that pixel
    /// centres of the averaged image land on whole numbers.
    fn to_fixed_point(&self, point: &Vector3<f64>) -> Option<Point> {
        let pixel = self.eye.project(point)?;
        let fixed = |coordinate: f64| {
            ((coordinate + 0.5) * self.scale - 0.5) * f64::from(1 << SUBPIXEL_BITS)
        };
        let (x, y) = (fixed(pixel.x), fixed(pixel.y));
        let limit = f64::from(i32::MAX / 4);
        if x.abs() > limit || y.abs() > limit {
            return None;
        }
        Some(Point::new(x.round() as i32, y.round() as i32))
    }
}

/// Diffuse shading of a flat surface by its normal: light from above and in front.
fn face_shade(normal: &Vector3<f64>) -> f64 {
    let light = Vector3::new(0.0, -1.0, -0.6).normalize();
    AMBIENT + DIFFUSE * normal.dot(&light).max(0.0)
}

/// Sutherland–Hodgman clipping of a convex polygon against the plane z = NEAR_PLANE_M.
fn clip_to_near_plane(polygon: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let mut clipped = Vec::with_capacity(polygon.len() + 2);
    for (index, current) in polygon.iter().enumerate() {
        let next = &polygon[(index + 1) % polygon.len()];
        let current_inside = current.z >= NEAR_PLANE_M;
        let next_inside = next.z >= NEAR_PLANE_M;
        if current_inside {
            clipped.push(*current);
        }
        if current_inside != next_inside {
            let t = (NEAR_PLANE_M - current.z) / (next.z - current.z);
            clipped.push(current + (next - current) * t);
        }
    }
    clipped
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_plane_clipping_keeps_the_front_part() {
        let square = [
            Vector3::new(-1.0, 0.0, -1.0),
            Vector3::new(1.0, 0.0, -1.0),
            Vector3::new(1.0, 0.0, 1.0),
            Vector3::new(-1.0, 0.0, 1.0),
        ];
        let clipped = clip_to_near_plane(&square);
        assert_eq!(clipped.len(), 4);
        assert!(clipped.iter().all(|point| point.z >= NEAR_PLANE_M - 1e-12));
        assert!(clip_to_near_plane(&square.map(|p| p - Vector3::new(0.0, 0.0, 5.0))).is_empty());
    }
}
