//! The synthetic headlamp workcell camera over `rovis_sim::headlamp`: one assembly per
//! frame, good and defective ones in turn, so the inspection tasks have something to judge
//! without a robot cell. Each frame's `source` says what the assembly is ("assembly 7: LWR
//! drive missing"), which is what a test or a demo compares the verdict with.

use rovis_sim::headlamp::{
    HEADLAMP_HEIGHT, HEADLAMP_WIDTH, Variation, headlamp, workcell_assembly,
};

use crate::cameras::driver::{
    CameraDescription, CameraDriver, Capture, CaptureMetadata, EyesNeeded,
};
use crate::config::WorkcellCameraConfig;

/// The exposure reported in frame metadata (the simulation has no exposure control).
const EXPOSURE_US: u32 = 8_000;

#[derive(Debug)]
pub struct WorkcellDriver {
    config: WorkcellCameraConfig,
    description: String,
    /// The next assembly to show, from 0.
    next: u64,
}

impl WorkcellDriver {
    pub fn new(config: &WorkcellCameraConfig, description: &str) -> Self {
        Self {
            config: config.clone(),
            description: description.to_owned(),
            next: 0,
        }
    }
}

impl CameraDriver for WorkcellDriver {
    /// Renders each frame: nothing to keep fresh while nobody looks.
    fn renders_on_demand(&self) -> bool {
        true
    }

    fn describe(&self) -> CameraDescription {
        CameraDescription {
            driver: "workcell",
            description: self.description.clone(),
            width: HEADLAMP_WIDTH as u32,
            height: HEADLAMP_HEIGHT as u32,
            eyes: 1,
            pan_tilt: None,
            calibration: None,
        }
    }

    fn open(&mut self) -> Result<(), String> {
        Ok(())
    }

    fn capture(&mut self, _needed: EyesNeeded) -> Result<Capture, String> {
        let index = self.next;
        self.next += 1;
        let (assembly, label) = workcell_assembly(index, self.config.good_per_defect);
        // Every frame its own play and light, reproducible from the seed.
        let seed = self.config.seed.wrapping_mul(1_000_003).wrapping_add(index);
        let scene =
            headlamp(&assembly, &Variation::WORKCELL, seed).map_err(|error| error.to_string())?;
        Ok(Capture {
            eyes: vec![scene.image],
            metadata: CaptureMetadata {
                exposure_us: EXPOSURE_US,
                source: Some(format!("assembly {index}: {label}")),
                ..CaptureMetadata::default()
            },
            captured_at: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::prelude::*;

    #[test]
    fn frames_are_14_mp_assemblies_labelled_with_what_is_wrong() {
        let mut driver = WorkcellDriver::new(&WorkcellCameraConfig::default(), "line 1");
        assert_eq!(driver.describe().width, 4608);
        let first = driver.capture(EyesNeeded::Left).unwrap();
        assert_eq!((first.eyes[0].cols(), first.eyes[0].rows()), (4608, 3288));
        assert_eq!(first.metadata.source.as_deref(), Some("assembly 0: good"));
        let second = driver.capture(EyesNeeded::Left).unwrap();
        assert_eq!(
            second.metadata.source.as_deref(),
            Some("assembly 1: ring damaged")
        );
        // The same config shows the same frames again.
        let mut again = WorkcellDriver::new(&WorkcellCameraConfig::default(), "line 1");
        assert_eq!(
            again.capture(EyesNeeded::Left).unwrap().eyes[0]
                .data_bytes()
                .unwrap(),
            first.eyes[0].data_bytes().unwrap()
        );
    }

    #[test]
    fn the_shipped_tasks_judge_a_whole_cycle_as_its_labels_say() {
        let templates = rovis_sim::headlamp::workcell_templates().unwrap();
        let tasks = crate::inspection::built_in_tasks().unwrap();
        // Two cycles' worth of play and light (every defect twice), seed 1 as shipped.
        let mut driver = WorkcellDriver::new(&WorkcellCameraConfig::default(), "");
        for _ in 0..36 {
            let capture = driver.capture(EyesNeeded::Left).unwrap();
            let source = capture.metadata.source.unwrap();
            let label = source.split(": ").nth(1).unwrap();
            for (name, task) in &tasks {
                let result = rovis_vision::inspect::run(
                    task,
                    &capture.eyes[0],
                    &templates,
                    &rovis_vision::Cancel::never(),
                )
                .unwrap();
                let reasons: Vec<&str> = result
                    .steps
                    .iter()
                    .map(|step| step.reason.as_str())
                    .collect();
                assert_eq!(
                    result.passed,
                    rovis_sim::headlamp::rejected_by(label) != Some(*name),
                    "{name} on {source}: {reasons:?}"
                );
            }
        }
    }
}
