//! Writes synthetic headlamp assemblies to look at, a quarter of the workcell camera's size:
//! `cargo run -p rovis-vision --example render_headlamp -- OUTDIR` writes good.png and one image
//! per defect (ring, screw, lwr-displaced, lwr-rotated, lwr-missing, bulb-missing).

use opencv::core::{Size, Vector};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;
use rovis_vision::sim::headlamp::{HeadlampAssembly, Placement, Variation, headlamp};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out_dir = std::env::args().nth(1).unwrap_or_else(|| ".".into());
    let good = HeadlampAssembly::GOOD;
    let cases = [
        ("good", good),
        (
            "ring",
            HeadlampAssembly {
                ring_damaged: true,
                ..good
            },
        ),
        (
            "screw",
            HeadlampAssembly {
                screw_height_px: 420.0,
                ..good
            },
        ),
        (
            "lwr-displaced",
            HeadlampAssembly {
                lwr: Placement::Displaced(40.0, -25.0),
                ..good
            },
        ),
        (
            "lwr-rotated",
            HeadlampAssembly {
                lwr: Placement::Rotated(8.0),
                ..good
            },
        ),
        (
            "lwr-missing",
            HeadlampAssembly {
                lwr: Placement::Missing,
                ..good
            },
        ),
        (
            "bulb-missing",
            HeadlampAssembly {
                bulb_holder: Placement::Missing,
                ..good
            },
        ),
    ];
    for (index, (name, assembly)) in cases.iter().enumerate() {
        let started = std::time::Instant::now();
        let scene = headlamp(assembly, &Variation::WORKCELL, index as u64 + 1)?;
        let elapsed = started.elapsed();
        let mut small = Mat::default();
        imgproc::resize(
            &scene.image,
            &mut small,
            Size::new(1152, 822),
            0.0,
            0.0,
            imgproc::INTER_AREA,
        )?;
        let path = format!("{out_dir}/{name}.png");
        imgcodecs::imwrite(&path, &small, &Vector::new())?;
        println!(
            "{path} ({:.0} ms): {:?}",
            elapsed.as_secs_f64() * 1e3,
            scene.truth
        );
    }
    Ok(())
}
