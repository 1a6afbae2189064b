//! Writes synthetic headlamp assemblies: `cargo run -p rovis-sim --example render_headlamp --
//! OUTDIR [full]` writes nominal.png (no play, no light change: cut templates from it), good.png
//! and one image per defect (ring, screw, lwr-displaced, lwr-rotated, lwr-missing,
//! bulb-missing), a quarter of the workcell camera's size to look at, or with `full` at its
//! 4608x3288 as JPEG (nominal stays PNG) to inspect.

use opencv::core::{Size, Vector};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;
use rovis_sim::headlamp::{HeadlampAssembly, Placement, Variation, headlamp};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out_dir = std::env::args().nth(1).unwrap_or_else(|| ".".into());
    let full = std::env::args()
        .nth(2)
        .is_some_and(|argument| argument == "full");
    let nominal = headlamp(&HeadlampAssembly::GOOD, &Variation::NONE, 1)?;
    imgcodecs::imwrite(
        format!("{out_dir}/nominal.png"),
        &nominal.image,
        &Vector::from_slice(&[imgcodecs::IMWRITE_PNG_COMPRESSION, 1]),
    )?;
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
        let path = if full {
            let path = format!("{out_dir}/{name}.jpg");
            let quality = Vector::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, 95]);
            imgcodecs::imwrite(&path, &scene.image, &quality)?;
            path
        } else {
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
            path
        };
        println!(
            "{path} ({:.0} ms): {:?}",
            elapsed.as_secs_f64() * 1e3,
            scene.truth
        );
    }
    Ok(())
}
