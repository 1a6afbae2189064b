//! Renders one synthetic stereo frame to PNG files and prints the ground truth, so a person can
//! look at the scene: `cargo run -p rovis-sim --example render_scene -- LUX KELVIN PAN TILT OUTDIR`.

use opencv::core::Vector;
use opencv::imgcodecs;
use rovis_sim::{Illumination, StereoRig, SyntheticStereoCamera};
use rovis_vision::pan_tilt::PanTilt;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arguments: Vec<String> = std::env::args().skip(1).collect();
    let number = |index: usize, default: f64| {
        arguments
            .get(index)
            .and_then(|value| value.parse().ok())
            .unwrap_or(default)
    };
    let illumination = Illumination {
        illuminance_lux: number(0, 570.0),
        color_temperature_k: number(1, 4000.0),
    };
    let pose = PanTilt {
        pan_deg: number(2, 0.0),
        tilt_deg: number(3, 15.0),
    };
    let out_dir = arguments.get(4).cloned().unwrap_or_else(|| ".".into());
    let mut camera = SyntheticStereoCamera::new(StereoRig::default(), illumination, pose, 1)?;
    let frame = camera.render(1)?;
    let jpeg = Vector::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, 85]);
    imgcodecs::imwrite(format!("{out_dir}/left.jpg"), &frame.left, &jpeg)?;
    imgcodecs::imwrite(format!("{out_dir}/left.png"), &frame.left, &Vector::new())?;
    imgcodecs::imwrite(format!("{out_dir}/right.png"), &frame.right, &Vector::new())?;
    for object in camera.ground_truth()? {
        println!("{object:?}");
    }
    Ok(())
}
