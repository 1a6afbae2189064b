//! Command-line values: rectangles, points, intervals, and where a vision command's image
//! comes from.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::ValueEnum;
use rovis_client::proto as pb;

use super::files::encoding_for;

fn parse_numbers(text: &str, count: usize, what: &str) -> Result<Vec<u32>, String> {
    let numbers: Result<Vec<u32>, _> = text
        .split(',')
        .map(|part| part.trim().parse::<u32>())
        .collect();
    match numbers {
        Ok(numbers) if numbers.len() == count => Ok(numbers),
        _ => Err(format!(
            "expected {what} as {count} comma-separated whole numbers"
        )),
    }
}

pub fn parse_rect(text: &str) -> Result<pb::Rect, String> {
    let numbers = parse_numbers(text, 4, "X,Y,W,H")?;
    Ok(pb::Rect {
        x: numbers[0],
        y: numbers[1],
        width: numbers[2],
        height: numbers[3],
    })
}

/// `count` comma-separated finite numbers.
fn parse_floats(text: &str, count: usize, what: &str) -> Result<Vec<f64>, String> {
    let values: Result<Vec<f64>, _> = text
        .split(',')
        .map(|part| part.trim().parse::<f64>())
        .collect();
    match values {
        Ok(values) if values.len() == count && values.iter().all(|value| value.is_finite()) => {
            Ok(values)
        }
        _ => Err(format!(
            "expected {what} as {count} comma-separated numbers"
        )),
    }
}

pub fn parse_point(text: &str) -> Result<pb::Point2, String> {
    let values = parse_floats(text, 2, "U,V")?;
    Ok(pb::Point2 {
        x: values[0],
        y: values[1],
    })
}

pub fn parse_point3(text: &str) -> Result<pb::Point3, String> {
    let values = parse_floats(text, 3, "X,Y,Z")?;
    Ok(pb::Point3 {
        x: values[0],
        y: values[1],
        z: values[2],
    })
}

/// A pose as a controller reports it: `x,y,z` in metres, then the unit quaternion
/// `qw,qx,qy,qz` (the order `poses.csv` names its columns in).
pub fn pose(values: [f64; 7]) -> pb::Transform {
    let [x, y, z, w, qx, qy, qz] = values;
    pb::Transform {
        translation: Some(pb::Point3 { x, y, z }),
        rotation: Some(pb::Quaternion {
            w,
            x: qx,
            y: qy,
            z: qz,
        }),
    }
}

pub fn parse_pose(text: &str) -> Result<pb::Transform, String> {
    let values = parse_floats(text, 7, "X,Y,Z,QW,QX,QY,QZ")?;
    Ok(pose(std::array::from_fn(|i| values[i])))
}

/// A head's pan and tilt in degrees.
pub fn parse_pan_tilt(text: &str) -> Result<pb::PanTiltPose, String> {
    let values = parse_floats(text, 2, "PAN,TILT")?;
    Ok(pb::PanTiltPose {
        pan_deg: values[0],
        tilt_deg: values[1],
    })
}

/// A width and height in metres.
pub fn parse_size2(text: &str) -> Result<(f64, f64), String> {
    let values = parse_floats(text, 2, "W,H")?;
    Ok((values[0], values[1]))
}

/// The request's image: a camera eye's newest frame or a file.
impl SourceArguments {
    /// An image file as the source.
    pub fn image(path: PathBuf) -> Self {
        Self {
            camera: None,
            eye: EyeArgument::Left,
            image: Some(path),
        }
    }
}

pub fn frame_source(
    SourceArguments { camera, eye, image }: SourceArguments,
) -> anyhow::Result<pb::FrameSource> {
    if eye == EyeArgument::Both {
        bail!("--eye both does not apply here; choose left or right");
    }
    let source = match (camera, image) {
        (Some(camera_id), _) => pb::frame_source::Source::Camera(pb::CameraRef {
            camera_id,
            eye: eye.proto() as i32,
        }),
        (None, Some(path)) => {
            let data =
                std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
            pb::frame_source::Source::Image(pb::Image {
                encoding: encoding_for(&path)? as i32,
                width: 0,
                height: 0,
                data,
            })
        }
        (None, None) => bail!("give --camera CAMERA or --image FILE"),
    };
    Ok(pb::FrameSource {
        source: Some(source),
    })
}

pub fn parse_interval(text: &str) -> Result<pb::HueInterval, String> {
    let numbers = parse_numbers(text, 2, "LO,HI")?;
    Ok(pb::HueInterval {
        lo: numbers[0],
        hi: numbers[1],
    })
}

/// The image a vision command works on: a camera eye's newest frame or a file.
#[derive(Debug, clap::Args)]
pub struct SourceArguments {
    /// Use this camera's newest frame...
    #[arg(long, required_unless_present = "image", conflicts_with = "image")]
    camera: Option<String>,
    /// ...of this eye.
    #[arg(long, value_enum, default_value_t = EyeArgument::Left)]
    eye: EyeArgument,
    /// Or an image file (PNG or JPEG).
    #[arg(long, value_name = "FILE")]
    image: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EyeArgument {
    Left,
    Right,
    Both,
}

impl EyeArgument {
    pub fn proto(self) -> pb::Eye {
        match self {
            EyeArgument::Left => pb::Eye::Left,
            EyeArgument::Right => pb::Eye::Right,
            EyeArgument::Both => pb::Eye::Unspecified,
        }
    }
}

/// Interval width and chroma thresholds, shared by the vision commands.
#[derive(Debug, clap::Args)]
pub struct ThresholdArguments {
    /// Interval width in hue steps (1..179).
    #[arg(long, default_value_t = 20)]
    pub width: u32,
    /// Minimum saturation of a chromatic pixel (0 disables; server default 60).
    #[arg(long)]
    pub s_min: Option<u32>,
    /// Minimum value (brightness) of a chromatic pixel (0 disables; server default 12).
    #[arg(long)]
    pub v_min: Option<u32>,
}

/// The object classes examples can be taught for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClassArgument {
    Bottle,
    Glass,
    Handle,
}

impl ClassArgument {
    pub fn proto(self) -> pb::ObjectClass {
        match self {
            ClassArgument::Bottle => pb::ObjectClass::Bottle,
            ClassArgument::Glass => pb::ObjectClass::Glass,
            ClassArgument::Handle => pb::ObjectClass::Handle,
        }
    }
}
