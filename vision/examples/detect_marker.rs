//! Finds a model image in a scene image and draws what was found, so a person can check a
//! container's marker before registering it:
//! `cargo run -p rovis-vision --example detect_marker -- MODEL.png SCENE.png [OUT.png]`.
//! With no arguments it renders the synthetic fridge and looks for its label.

use opencv::core::Vector;
use opencv::imgcodecs;
use rovis_vision::container::MarkerModel;
use rovis_vision::overlay::{ContainerOverlay, draw_container};
use rovis_vision::sim::{Illumination, PanTilt, StereoRig, SyntheticStereoCamera, fridge_label};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arguments: Vec<String> = std::env::args().skip(1).collect();
    let (model, scene) = match (arguments.first(), arguments.get(1)) {
        (Some(model), Some(scene)) => (
            imgcodecs::imread(model, imgcodecs::IMREAD_COLOR)?,
            imgcodecs::imread(scene, imgcodecs::IMREAD_COLOR)?,
        ),
        _ => {
            let mut camera = SyntheticStereoCamera::new(
                StereoRig::default(),
                Illumination::OFFICE,
                PanTilt::default(),
                1,
            )?;
            (fridge_label()?, camera.render(1)?.left)
        }
    };
    let output = arguments
        .get(2)
        .cloned()
        .unwrap_or_else(|| "marker.png".into());
    let model = MarkerModel::new(&model)?;
    println!("model: {} features", model.feature_count());
    let started = std::time::Instant::now();
    match model.detect(&scene, None)? {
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
            let picture = draw_container(
                &scene,
                &ContainerOverlay {
                    marker: found.corners,
                    inliers: &inliers,
                    box_corners: None,
                    label: format!("{} inliers", inliers.len()),
                },
            )?;
            imgcodecs::imwrite(&output, &picture, &Vector::new())?;
            println!("wrote {output}");
        }
        Err(rejection) => println!("not found: {rejection}"),
    }
    Ok(())
}
