//! Grabs frames from a GenICam camera and prints what arrives: `cargo run -p rovis-genicam
//! --example grab -- 127.0.0.1 50` (device, frames).

use std::time::Duration;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut arguments = std::env::args().skip(1);
    let device = arguments.next().unwrap_or_else(|| "127.0.0.1".into());
    let count: usize = arguments.next().map_or(Ok(10), |n| n.parse())?;
    let camera = rovis_genicam::Camera::open(&device)?;
    let stream = camera.stream(4, &rovis_genicam::StreamTuning::default())?;
    camera.start_acquisition()?;
    for _ in 0..count {
        match stream.pop(Duration::from_secs(2)) {
            Some(buffer) => println!(
                "frame {} {:?} {}x{} {} bytes {}",
                buffer.frame_id(),
                buffer.status(),
                buffer.width(),
                buffer.height(),
                buffer.data().len(),
                buffer.pixel_format().name()
            ),
            None => println!("timeout"),
        }
    }
    camera.stop_acquisition()?;
    println!("{:?}", stream.statistics());
    Ok(())
}
