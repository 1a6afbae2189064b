//! Finds a model image in a scene image and draws what was found, so a person can check a
//! container's marker before registering it:
//! `cargo run -p rovis-vision --example detect_marker -- MODEL.png SCENE.png [OUT.png]`, or
//! `... --example detect_marker -- [OUT.jpg]` for the synthetic fridge.
//! With no arguments it renders the synthetic fridge, looks for its label and draws the
//! fridge's box from the label's pose; a .jpg output is written as JPEG.

use opencv::core::Vector;
use opencv::imgcodecs;
use rovis_sim::{Illumination, StereoRig, SyntheticStereoCamera, fridge_geometry, fridge_label};
use rovis_vision::Cancel;
use rovis_vision::container::MarkerModel;
use rovis_vision::container::box_roi::project_box;
use rovis_vision::overlay::{ContainerOverlay, draw_container};
use rovis_vision::pan_tilt::PanTilt;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arguments: Vec<String> = std::env::args().skip(1).collect();
    // The synthetic fridge (when no images are given) comes with its calibration and geometry,
    // so the container's box is drawn too.
    let (model, scene, posing, output) = match (arguments.first(), arguments.get(1)) {
        (Some(model), Some(scene)) => (
            imgcodecs::imread(model, imgcodecs::IMREAD_COLOR)?,
            imgcodecs::imread(scene, imgcodecs::IMREAD_COLOR)?,
            None,
            arguments.get(2).cloned(),
        ),
        _ => {
            let mut camera = SyntheticStereoCamera::new(
                StereoRig::default(),
                Illumination::OFFICE,
                PanTilt {
                    pan_deg: 10.0,
                    tilt_deg: 5.0,
                },
                1,
            )?;
            let eye = camera.calibration().left.clone();
            (
                fridge_label()?,
                camera.render(1)?.left,
                Some((eye, fridge_geometry())),
                arguments.first().cloned(),
            )
        }
    };
    let output = output.unwrap_or_else(|| "marker.png".into());
    let model = MarkerModel::new(&model)?;
    println!("model: {} features", model.feature_count());
    let started = std::time::Instant::now();
    match model.detect(&scene, None, &Cancel::never())? {
        Ok(found) => {
            println!(
                "found in {:.0} ms: {} matches, {} inliers, homography rms {:.2} px",
                started.elapsed().as_secs_f64() * 1e3,
                found.matches,
                found.inliers.len(),
                found.homography_rms_px
            );
            for corner in &found.corners {
                println!("  corner ({:.1}, {:.1})", corner.x, corner.y);
            }
            let inliers: Vec<_> = found.inliers.iter().map(|(_, frame)| *frame).collect();
            let projected = match &posing {
                Some((eye, geometry)) => {
                    let pose = geometry.marker_pose(&model, &found, eye)?;
                    println!(
                        "marker at ({:.1}, {:.1}, {:.1}) mm",
                        pose.translation.x * 1e3,
                        pose.translation.y * 1e3,
                        pose.translation.z * 1e3
                    );
                    Some(project_box(eye, &geometry.box_in_eye(&pose))?)
                }
                None => None,
            };
            let picture = draw_container(
                &scene,
                &ContainerOverlay {
                    marker: found.corners,
                    inliers: &inliers,
                    box_corners: projected.as_ref().map(|projected| &projected.corners),
                    label: format!("{} inliers", inliers.len()),
                },
            )?;
            let quality = Vector::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, 80]);
            imgcodecs::imwrite(&output, &picture, &quality)?;
            println!("wrote {output}");
        }
        Err(rejection) => println!("not found: {rejection}"),
    }
    Ok(())
}
