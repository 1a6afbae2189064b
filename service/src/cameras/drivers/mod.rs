//! The camera drivers: a synthetic stereo camera over the FRIEND scene, the workcell's 14 MP
//! headlamp camera, recordings replayed from files, real devices through OpenCV, and GenICam
//! industrial cameras through Aravis.

pub mod files;
pub mod genicam;
pub mod opencv_capture;
#[cfg(feature = "sim")]
pub mod synthetic;
#[cfg(feature = "sim")]
pub mod workcell;

use super::{CameraDriver, DriverFactory};
use crate::config::{CameraConfig, DriverConfig};
use crate::error::ServiceError;

/// The driver a camera's config asks for.
pub fn driver_factory(config: &CameraConfig) -> Result<DriverFactory, ServiceError> {
    let description = config.description.clone();
    let calibration = match &config.calibration {
        Some(path) => Some(
            crate::config::calibration_file::load(path).map_err(|reason| {
                ServiceError::Internal(format!("camera '{}': calibration {reason}", config.id))
            })?,
        ),
        None => None,
    };
    let factory: DriverFactory = match config.driver() {
        #[cfg(feature = "sim")]
        Some(DriverConfig::Synthetic(synthetic)) => {
            let synthetic = synthetic.clone();
            Box::new(move || {
                Ok(
                    Box::new(synthetic::SyntheticDriver::new(&synthetic, &description)?)
                        as Box<dyn CameraDriver>,
                )
            })
        }
        #[cfg(feature = "sim")]
        Some(DriverConfig::Workcell(workcell)) => {
            let workcell = workcell.clone();
            Box::new(move || {
                Ok(
                    Box::new(workcell::WorkcellDriver::new(&workcell, &description))
                        as Box<dyn CameraDriver>,
                )
            })
        }
        Some(DriverConfig::Files(files)) => {
            let path = files.path.clone();
            Box::new(move || {
                Ok(Box::new(files::FilesDriver::new(
                    &path,
                    &description,
                    calibration.clone(),
                )) as Box<dyn CameraDriver>)
            })
        }
        Some(DriverConfig::Opencv(opencv)) => {
            let opencv = opencv.clone();
            Box::new(move || {
                Ok(Box::new(opencv_capture::OpencvDriver::new(
                    &opencv,
                    &description,
                    calibration.clone(),
                )) as Box<dyn CameraDriver>)
            })
        }
        Some(DriverConfig::Genicam(genicam)) => {
            let genicam = genicam.clone();
            Box::new(move || {
                Ok(
                    Box::new(genicam::GenicamDriver::new(&genicam, &description))
                        as Box<dyn CameraDriver>,
                )
            })
        }
        #[cfg(not(feature = "sim"))]
        Some(DriverConfig::Synthetic(_) | DriverConfig::Workcell(_)) => {
            return Err(ServiceError::Internal(format!(
                "camera '{}' needs the simulator, which this rovisd is built without (config not validated)",
                config.id
            )));
        }
        None => {
            return Err(ServiceError::Internal(format!(
                "camera '{}' has no driver (config not validated)",
                config.id
            )));
        }
    };
    Ok(factory)
}
