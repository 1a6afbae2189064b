//! The synthetic headlamp workcell camera over `rovis_sim::headlamp`: one assembly per
//! frame, good and defective ones in turn, so the inspection tasks have something to judge
//! without a robot cell. Each frame's `source` says what the assembly is ("assembly 7: LWR
//! drive missing"), which is what a test or a demo compares the verdict with.

use rovis_sim::headlamp::{HEADLAMP_HEIGHT, HEADLAMP_WIDTH, workcell_frame};

use crate::cameras::driver::{CameraDescription, CameraDriver, Capture, CaptureMetadata, Eye};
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

    fn capture(&mut self, _needed: Eye) -> Result<Option<Capture>, String> {
        let index = self.next;
        self.next += 1;
        let (scene, label) = workcell_frame(index, self.config.seed, self.config.good_per_defect)
            .map_err(|error| error.to_string())?;
        Ok(Some(Capture {
            eyes: vec![scene.image],
            metadata: CaptureMetadata {
                exposure_us: EXPOSURE_US,
                source: Some(format!("assembly {index}: {label}")),
                ..CaptureMetadata::default()
            },
            captured_at: None,
        }))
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
        let first = driver.capture(Eye::Left).unwrap().unwrap();
        assert_eq!((first.eyes[0].cols(), first.eyes[0].rows()), (4608, 3288));
        assert_eq!(first.metadata.source.as_deref(), Some("assembly 0: good"));
        let second = driver.capture(Eye::Left).unwrap().unwrap();
        assert_eq!(
            second.metadata.source.as_deref(),
            Some("assembly 1: ring damaged")
        );
        // The same config shows the same frames again.
        let mut again = WorkcellDriver::new(&WorkcellCameraConfig::default(), "line 1");
        assert_eq!(
            again.capture(Eye::Left).unwrap().unwrap().eyes[0]
                .data_bytes()
                .unwrap(),
            first.eyes[0].data_bytes().unwrap()
        );
    }
}
