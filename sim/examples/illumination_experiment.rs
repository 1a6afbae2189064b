//! The ROVIS paper's illumination experiment (Table I, Fig. 8) on the synthetic scene:
//!
//!     cargo run --release -p rovis-sim --example illumination_experiment -- [OUT_DIR] [LUX,LUX,...] [LAYOUTS]
//!
//! prints Table I as Markdown and writes OUT_DIR/table1.md and OUT_DIR/fig8.svg (default
//! OUT_DIR: illumination-experiment). Levels default to the paper's 15..570 lx. LAYOUTS is
//! `evaluation` (the default: the layouts nothing is tuned on), `tuning`, `fixed` (the scene's
//! first layout), seeds like 7,8,9, or the varied trays and lit objects of
//! `rovis_sim::Layout::varied` as `varied` (its evaluation seeds), `varied-tuning` or
//! `varied:7,8,9`.

use std::path::PathBuf;
use std::process::ExitCode;

use rovis_sim::evaluation::{
    COLOUR_TEMPERATURES_K, Method, PAPER_LEVELS_LUX, illumination_experiment,
};
use rovis_sim::{
    EVALUATION_LAYOUTS, Layout, TUNING_LAYOUTS, VARIED_EVALUATION_LAYOUTS, VARIED_TUNING_LAYOUTS,
};

fn main() -> ExitCode {
    let mut arguments = std::env::args().skip(1);
    let out = PathBuf::from(
        arguments
            .next()
            .unwrap_or_else(|| "illumination-experiment".into()),
    );
    let levels: Vec<f64> = match arguments.next().filter(|list| list != "paper") {
        Some(list) => match list.split(',').map(str::parse).collect() {
            Ok(levels) => levels,
            Err(error) => {
                eprintln!(
                    "illumination_experiment: levels must be numbers like 15,200,570 (or `paper`): {error}"
                );
                return ExitCode::from(2);
            }
        },
        None => PAPER_LEVELS_LUX.to_vec(),
    };
    let layouts: Vec<Layout> = match arguments.next().as_deref() {
        None | Some("evaluation") => EVALUATION_LAYOUTS.map(Layout::seeded).to_vec(),
        Some("tuning") => TUNING_LAYOUTS.map(Layout::seeded).to_vec(),
        Some("fixed") => vec![Layout::fixed()],
        Some("varied") => VARIED_EVALUATION_LAYOUTS.map(Layout::varied).collect(),
        Some("varied-tuning") => VARIED_TUNING_LAYOUTS.map(Layout::varied).collect(),
        Some(list) if list.starts_with("varied:") => match seeds(&list["varied:".len()..]) {
            Ok(seeds) => seeds.into_iter().map(Layout::varied).collect(),
            Err(error) => return bad_layouts(&error),
        },
        Some(list) => match seeds(list) {
            Ok(seeds) => seeds.into_iter().map(Layout::seeded).collect(),
            Err(error) => return bad_layouts(&error),
        },
    };
    let total = layouts.len() * levels.len() * COLOUR_TEMPERATURES_K.len();
    let mut done = 0;
    let experiment =
        match illumination_experiment(&layouts, &levels, &COLOUR_TEMPERATURES_K, 1, |step| {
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
    println!("{}", experiment.depth_by_class_markdown());
    // Where the closed loop is worst in depth, for whoever improves it.
    let mut worst: Vec<_> = experiment
        .samples
        .iter()
        .filter(|sample| sample.method == Method::ClosedLoop)
        .filter_map(|sample| sample.depth.map(|depth| (depth, sample)))
        .collect();
    worst.sort_by(|a, b| b.0.0.abs().total_cmp(&a.0.0.abs()));
    for ((error, sigma), sample) in worst.iter().take(5) {
        println!(
            "closed loop Ze {:+.1} mm (σ {:.1} mm): {} of layout {} at {} lx, {} K",
            error * 1e3,
            sigma * 1e3,
            sample.object,
            layout_name(sample),
            sample.lux,
            sample.kelvin
        );
    }
    let mut sizes: Vec<_> = experiment
        .samples
        .iter()
        .filter(|sample| sample.method == Method::ClosedLoop)
        .filter_map(|sample| sample.errors.map(|errors| (errors[3], sample)))
        .filter(|(size, _)| size.is_finite())
        .collect();
    sizes.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (size, sample) in sizes.iter().take(3) {
        println!(
            "closed loop |size error| {:.1} mm: {} of layout {} at {} lx, {} K",
            size * 1e3,
            sample.object,
            layout_name(sample),
            sample.lux,
            sample.kelvin
        );
    }
    for sample in experiment
        .samples
        .iter()
        .filter(|sample| sample.method == Method::ClosedLoop && sample.errors.is_none())
    {
        println!(
            "closed loop lost {} of layout {} at {} lx, {} K",
            sample.object,
            layout_name(sample),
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

/// "fixed" or the layout's seed.
fn layout_name(sample: &rovis_sim::evaluation::Sample) -> String {
    sample
        .layout
        .map_or_else(|| "fixed".to_owned(), |seed| seed.to_string())
}

fn seeds(list: &str) -> Result<Vec<u64>, std::num::ParseIntError> {
    list.split(',').map(str::parse).collect()
}

fn bad_layouts(error: &std::num::ParseIntError) -> ExitCode {
    eprintln!(
        "illumination_experiment: layouts are `evaluation`, `tuning`, `fixed`, `varied`, `varied-tuning`, seeds like 7,8,9 or varied:7,8,9: {error}"
    );
    ExitCode::from(2)
}
