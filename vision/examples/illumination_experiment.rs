//! The ROVIS paper's illumination experiment (Table I, Fig. 8) on the synthetic scene:
//!
//!     cargo run --release -p rovis-vision --example illumination_experiment -- [OUT_DIR] [LUX,LUX,...]
//!
//! prints Table I as Markdown and writes OUT_DIR/table1.md and OUT_DIR/fig8.svg (default
//! OUT_DIR: illumination-experiment). Levels default to the paper's 15..570 lx.

use std::path::PathBuf;
use std::process::ExitCode;

use rovis_vision::evaluation::{COLOUR_TEMPERATURES_K, PAPER_LEVELS_LUX, illumination_experiment};

fn main() -> ExitCode {
    let mut arguments = std::env::args().skip(1);
    let out = PathBuf::from(
        arguments
            .next()
            .unwrap_or_else(|| "illumination-experiment".into()),
    );
    let levels: Vec<f64> = match arguments.next() {
        Some(list) => match list.split(',').map(str::parse).collect() {
            Ok(levels) => levels,
            Err(error) => {
                eprintln!(
                    "illumination_experiment: levels must be numbers like 15,200,570: {error}"
                );
                return ExitCode::from(2);
            }
        },
        None => PAPER_LEVELS_LUX.to_vec(),
    };
    let total = levels.len() * COLOUR_TEMPERATURES_K.len();
    let mut done = 0;
    let experiment = match illumination_experiment(&levels, &COLOUR_TEMPERATURES_K, 1, |step| {
        done += 1;
        eprintln!("[{done}/{total}] {step}");
    }) {
        Ok(experiment) => experiment,
        Err(error) => {
            eprintln!("illumination_experiment: {error}");
            return ExitCode::FAILURE;
        }
    };
    let table = experiment.table_markdown();
    println!("{table}");
    // Where the closed loop is worst in depth, for whoever improves it.
    let mut worst: Vec<_> = experiment
        .samples
        .iter()
        .filter(|sample| sample.method == rovis_vision::evaluation::Method::ClosedLoop)
        .filter_map(|sample| sample.errors.map(|errors| (errors[2], sample)))
        .collect();
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (depth_error, sample) in worst.iter().take(3) {
        println!(
            "closed loop |Ze| {:.1} mm: {} at {} lx, {} K",
            depth_error * 1e3,
            sample.object,
            sample.lux,
            sample.kelvin
        );
    }
    let written = std::fs::create_dir_all(&out)
        .and_then(|()| std::fs::write(out.join("table1.md"), &table))
        .and_then(|()| std::fs::write(out.join("fig8.svg"), experiment.plot_svg()));
    if let Err(error) = written {
        eprintln!(
            "illumination_experiment: cannot write into {}: {error}",
            out.display()
        );
        return ExitCode::FAILURE;
    }
    eprintln!("wrote {0}/table1.md and {0}/fig8.svg", out.display());
    ExitCode::SUCCESS
}
