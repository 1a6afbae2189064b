//! The camera's sensor: scene light to 8-bit pixels with a fixed exposure, a dark signal, shot
//! and read noise, clipping and gamma encoding, so that dim scenes come out dark, noisy and
//! tinted, and bright ones clip.

use nalgebra::Vector3;
use opencv::core::{CV_8UC3, Mat, Scalar, Vec3b, Vec3f};
use opencv::prelude::*;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;

use rovis_vision::VisionError;

/// Illuminance at which a perfectly white surface just reaches full scale with the fixed exposure.
pub const FULL_SCALE_LUX: f64 = 800.0;
/// Electrons at full scale: a small industrial sensor pixel.
pub const FULL_WELL_ELECTRONS: f32 = 12_000.0;
/// Read noise of the sensor, in electrons.
pub const READ_NOISE_ELECTRONS: f32 = 8.0;
/// Signal without light (B, G, R), in electrons: what is left of dark current and the black
/// level after the camera's clamp, a few output levels of a 10-bit converter, uneven across the
/// colour channels. Invisible in office light, it tints dim scenes, and the white balance's
/// blue gain under a light bulb amplifies it: the hue of a dim object drifts, which is why a
/// fixed threshold interval fails in candle light while the closed loop follows the drift.
pub const DARK_SIGNAL_ELECTRONS: [f32; 3] = [30.0, 15.0, 8.0];
/// Display gamma of the camera's output (an sRGB-like power law).
pub const GAMMA: f64 = 2.2;
/// Entries in the gamma table: fine enough that quantisation of the linear signal stays below
/// one output level even in the steep dark end of the curve.
const GAMMA_TABLE_SIZE: usize = 1 << 14;
/// Representative wavelengths (micrometres) of the blue, green and red filters.
const CHANNEL_WAVELENGTHS_UM: [f64; 3] = [0.46, 0.54, 0.61];
/// The camera's fixed white balance is set for daylight.
const WHITE_BALANCE_K: f64 = 6500.0;
/// Second radiation constant of Planck's law, h c / k, in micrometre kelvin.
const PLANCK_C2_UM_K: f64 = 14_388.0;

/// Per-channel (B, G, R) linear gain of light with colour temperature `kelvin`, relative to the
/// daylight white balance and normalised to equal luminance, from Planck's law at each filter's
/// wavelength. At 2800 K this gives the orange cast of a light bulb under a daylight balance.
pub fn illuminant_gains(kelvin: f64) -> Vector3<f64> {
    let planck = |wavelength: f64, temperature: f64| {
        1.0 / ((PLANCK_C2_UM_K / (wavelength * temperature)).exp() - 1.0)
    };
    let relative = |channel: usize| {
        let wavelength = CHANNEL_WAVELENGTHS_UM[channel];
        planck(wavelength, kelvin) / planck(wavelength, WHITE_BALANCE_K)
    };
    let gains = Vector3::new(relative(0), relative(1), relative(2));
    let luminance = 0.0722 * gains.x + 0.7152 * gains.y + 0.2126 * gains.z;
    gains / luminance
}

/// How much of the illuminant's colour cast the camera's auto white balance removes, in log
/// space: real AWB leaves some warmth under a light bulb, and so does this one.
const AUTO_WHITE_BALANCE_STRENGTH: f64 = 0.8;

/// Digital gains (B, G, R; green fixed at 1) of the camera's auto white balance under light
/// of colour temperature `kelvin`: the inverse of the illuminant's cast, to
/// [`AUTO_WHITE_BALANCE_STRENGTH`]. White stays nearly neutral, so white fridge walls stay
/// achromatic under a bulb, as they do for a real camera.
pub fn auto_white_balance(kelvin: f64) -> Vector3<f64> {
    let cast = illuminant_gains(kelvin);
    cast.map(|gain| (gain / cast.y).powf(-AUTO_WHITE_BALANCE_STRENGTH))
}

/// Turns scene reflectance into sensor output. Public for benchmarks and experiments that
/// want the camera's noise model on images of their own.
#[derive(Debug, Clone)]
pub struct Sensor {
    gamma_table: Vec<u8>,
}

impl Default for Sensor {
    fn default() -> Self {
        Self::new()
    }
}

impl Sensor {
    pub fn new() -> Self {
        let gamma_table = (0..GAMMA_TABLE_SIZE)
            .map(|index| {
                let linear = index as f64 / (GAMMA_TABLE_SIZE - 1) as f64;
                (linear.powf(1.0 / GAMMA) * 255.0).round() as u8
            })
            .collect();
        Self { gamma_table }
    }

    /// Exposes `reflectance` (linear, CV_32FC3) under light of the given per-channel `gains`
    /// (already scaled by illuminance over full scale), adding seeded shot and read noise, then
    /// applies the digital `white_balance` gains (after the noise, as a camera does, so a
    /// channel that is weak under the light comes out noisier).
    pub fn expose(
        &self,
        reflectance: &Mat,
        gains: Vector3<f64>,
        white_balance: Vector3<f64>,
        seed: u64,
    ) -> Result<Mat, VisionError> {
        let mut output = Mat::new_rows_cols_with_default(
            reflectance.rows(),
            reflectance.cols(),
            CV_8UC3,
            Scalar::all(0.0),
        )?;
        let input = reflectance.data_typed::<Vec3f>()?;
        let pixels = output.data_typed_mut::<Vec3b>()?;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let electrons_per_unit =
            [gains.x as f32, gains.y as f32, gains.z as f32].map(|gain| gain * FULL_WELL_ELECTRONS);
        let read_variance = READ_NOISE_ELECTRONS * READ_NOISE_ELECTRONS;
        let table_scale = [
            white_balance.x as f32,
            white_balance.y as f32,
            white_balance.z as f32,
        ]
        .map(|gain| gain * (GAMMA_TABLE_SIZE - 1) as f32 / FULL_WELL_ELECTRONS);
        for (source, target) in input.iter().zip(pixels.iter_mut()) {
            for channel in 0..3 {
                let electrons =
                    source[channel] * electrons_per_unit[channel] + DARK_SIGNAL_ELECTRONS[channel];
                let normal: f32 = StandardNormal.sample(&mut rng);
                let noisy = electrons + (electrons + read_variance).sqrt() * normal;
                let index = (noisy * table_scale[channel]).clamp(0.0, (GAMMA_TABLE_SIZE - 1) as f32)
                    as usize;
                target[channel] = self.gamma_table[index];
            }
        }
        Ok(output)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn daylight_is_neutral_and_bulb_light_is_orange() {
        let daylight = illuminant_gains(WHITE_BALANCE_K);
        assert!((daylight.x - daylight.z).abs() < 1e-12 && (daylight.y - daylight.z).abs() < 1e-12);
        let bulb = illuminant_gains(2800.0);
        assert!(bulb.z > 1.5 * bulb.y && bulb.y > 2.0 * bulb.x, "{bulb}");
        let luminance = 0.0722 * bulb.x + 0.7152 * bulb.y + 0.2126 * bulb.z;
        assert!((luminance - 1.0).abs() < 1e-12);
    }

    #[test]
    fn exposure_is_dark_and_noisy_when_dim_and_clips_when_bright() {
        let sensor = Sensor::new();
        let grey =
            Mat::new_rows_cols_with_default(64, 64, opencv::core::CV_32FC3, Scalar::all(0.7))
                .unwrap();
        let statistics = |lux: f64| {
            let image = sensor
                .expose(
                    &grey,
                    Vector3::repeat(lux / FULL_SCALE_LUX),
                    Vector3::repeat(1.0),
                    7,
                )
                .unwrap();
            let values: Vec<f64> = image
                .data_bytes()
                .unwrap()
                .iter()
                .map(|v| f64::from(*v))
                .collect();
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            let variance =
                values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64;
            (mean, variance.sqrt() / mean)
        };
        let (dim_mean, dim_relative_noise) = statistics(15.0);
        let (office_mean, office_relative_noise) = statistics(570.0);
        let (bright_mean, _) = statistics(2000.0);
        assert!(
            dim_mean < 50.0 && office_mean > 150.0,
            "{dim_mean} {office_mean}"
        );
        assert!(
            dim_relative_noise > 2.0 * office_relative_noise,
            "{dim_relative_noise} {office_relative_noise}"
        );
        assert_eq!(bright_mean, 255.0);
        // Seeded: the same seed gives the same pixels.
        let first = sensor
            .expose(&grey, Vector3::repeat(0.5), Vector3::repeat(1.0), 3)
            .unwrap();
        let second = sensor
            .expose(&grey, Vector3::repeat(0.5), Vector3::repeat(1.0), 3)
            .unwrap();
        assert_eq!(first.data_bytes().unwrap(), second.data_bytes().unwrap());
    }
}
