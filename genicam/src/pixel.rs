//! The pixel formats rovisd turns into images: the PFNC codes a GenICam device puts in each
//! frame's leader, with the name its PixelFormat feature uses.

/// A frame's pixel layout, from the device's PFNC code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    Mono8,
    /// 10, 12 or 16 significant bits, one little-endian 16-bit word per pixel.
    Mono16 {
        bits: u8,
    },
    /// An 8-bit Bayer mosaic; the cell as PFNC names it, from the top-left pixel ("RG": red
    /// at (0,0), green beside it).
    Bayer8 {
        cell: BayerCell,
    },
    /// A 10, 12 or 16-bit Bayer mosaic, one little-endian 16-bit word per pixel.
    Bayer16 {
        cell: BayerCell,
        bits: u8,
    },
    /// 10 or 12 bits per pixel packed without padding (Mono12Packed, Mono10p).
    MonoPacked {
        packing: Packing,
    },
    /// A packed 10 or 12-bit Bayer mosaic (BayerRG12Packed, BayerRG12p).
    BayerPacked {
        cell: BayerCell,
        packing: Packing,
    },
    Rgb8,
    Bgr8,
    /// Any other code: delivered frames are refused with its number.
    Other(u32),
}

/// How 10 or 12-bit samples are packed, one after another with no padding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Packing {
    /// GigE Vision's "Packed" formats: two pixels in three bytes, each pixel's 8 high bits in a
    /// byte of its own, their low bits sharing the middle byte.
    GigE { bits: u8 },
    /// PFNC's "p" formats: the samples' bits in one stream, least significant first.
    Lsb { bits: u8 },
}

/// The 2x2 cell of a Bayer mosaic, named from its top-left pixel along the first row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BayerCell {
    Rggb,
    Bggr,
    Grbg,
    Gbrg,
}

fn mono_packed(packing: Packing) -> PixelFormat {
    PixelFormat::MonoPacked { packing }
}

fn bayer_packed(cell: BayerCell, packing: Packing) -> PixelFormat {
    PixelFormat::BayerPacked { cell, packing }
}

/// "12Packed" or "12p", as the formats' names end.
fn packed(packing: Packing) -> String {
    match packing {
        Packing::GigE { bits } => format!("{bits}Packed"),
        Packing::Lsb { bits } => format!("{bits}p"),
    }
}

impl PixelFormat {
    /// The format a frame's PFNC code names.
    pub fn from_code(code: u32) -> PixelFormat {
        use BayerCell::*;
        match code {
            0x0108_0001 => PixelFormat::Mono8,
            0x0110_0003 => PixelFormat::Mono16 { bits: 10 },
            0x0110_0005 => PixelFormat::Mono16 { bits: 12 },
            0x0110_0007 => PixelFormat::Mono16 { bits: 16 },
            0x0108_0008 => PixelFormat::Bayer8 { cell: Grbg },
            0x0108_0009 => PixelFormat::Bayer8 { cell: Rggb },
            0x0108_000a => PixelFormat::Bayer8 { cell: Gbrg },
            0x0108_000b => PixelFormat::Bayer8 { cell: Bggr },
            0x0110_000c => PixelFormat::Bayer16 {
                cell: Grbg,
                bits: 10,
            },
            0x0110_000d => PixelFormat::Bayer16 {
                cell: Rggb,
                bits: 10,
            },
            0x0110_000e => PixelFormat::Bayer16 {
                cell: Gbrg,
                bits: 10,
            },
            0x0110_000f => PixelFormat::Bayer16 {
                cell: Bggr,
                bits: 10,
            },
            0x0110_0010 => PixelFormat::Bayer16 {
                cell: Grbg,
                bits: 12,
            },
            0x0110_0011 => PixelFormat::Bayer16 {
                cell: Rggb,
                bits: 12,
            },
            0x0110_0012 => PixelFormat::Bayer16 {
                cell: Gbrg,
                bits: 12,
            },
            0x0110_0013 => PixelFormat::Bayer16 {
                cell: Bggr,
                bits: 12,
            },
            0x0110_002e => PixelFormat::Bayer16 {
                cell: Grbg,
                bits: 16,
            },
            0x0110_002f => PixelFormat::Bayer16 {
                cell: Rggb,
                bits: 16,
            },
            0x0110_0030 => PixelFormat::Bayer16 {
                cell: Gbrg,
                bits: 16,
            },
            0x0110_0031 => PixelFormat::Bayer16 {
                cell: Bggr,
                bits: 16,
            },
            0x010c_0004 => mono_packed(Packing::GigE { bits: 10 }),
            0x010c_0006 => mono_packed(Packing::GigE { bits: 12 }),
            0x010a_0046 => mono_packed(Packing::Lsb { bits: 10 }),
            0x010c_0047 => mono_packed(Packing::Lsb { bits: 12 }),
            0x010c_0026 => bayer_packed(Grbg, Packing::GigE { bits: 10 }),
            0x010c_0027 => bayer_packed(Rggb, Packing::GigE { bits: 10 }),
            0x010c_0028 => bayer_packed(Gbrg, Packing::GigE { bits: 10 }),
            0x010c_0029 => bayer_packed(Bggr, Packing::GigE { bits: 10 }),
            0x010c_002a => bayer_packed(Grbg, Packing::GigE { bits: 12 }),
            0x010c_002b => bayer_packed(Rggb, Packing::GigE { bits: 12 }),
            0x010c_002c => bayer_packed(Gbrg, Packing::GigE { bits: 12 }),
            0x010c_002d => bayer_packed(Bggr, Packing::GigE { bits: 12 }),
            0x010a_0052 => bayer_packed(Bggr, Packing::Lsb { bits: 10 }),
            0x010a_0054 => bayer_packed(Gbrg, Packing::Lsb { bits: 10 }),
            0x010a_0056 => bayer_packed(Grbg, Packing::Lsb { bits: 10 }),
            0x010a_0058 => bayer_packed(Rggb, Packing::Lsb { bits: 10 }),
            0x010c_0053 => bayer_packed(Bggr, Packing::Lsb { bits: 12 }),
            0x010c_0055 => bayer_packed(Gbrg, Packing::Lsb { bits: 12 }),
            0x010c_0057 => bayer_packed(Grbg, Packing::Lsb { bits: 12 }),
            0x010c_0059 => bayer_packed(Rggb, Packing::Lsb { bits: 12 }),
            0x0218_0014 => PixelFormat::Rgb8,
            0x0218_0015 => PixelFormat::Bgr8,
            other => PixelFormat::Other(other),
        }
    }

    /// The name the PixelFormat feature gives this format ("BayerRG8").
    pub fn name(self) -> String {
        let cell = |cell: BayerCell| match cell {
            BayerCell::Rggb => "RG",
            BayerCell::Bggr => "BG",
            BayerCell::Grbg => "GR",
            BayerCell::Gbrg => "GB",
        };
        match self {
            PixelFormat::Mono8 => "Mono8".into(),
            PixelFormat::Mono16 { bits } => format!("Mono{bits}"),
            PixelFormat::Bayer8 { cell: c } => format!("Bayer{}8", cell(c)),
            PixelFormat::Bayer16 { cell: c, bits } => format!("Bayer{}{bits}", cell(c)),
            PixelFormat::MonoPacked { packing } => format!("Mono{}", packed(packing)),
            PixelFormat::BayerPacked { cell: c, packing } => {
                format!("Bayer{}{}", cell(c), packed(packing))
            }
            PixelFormat::Rgb8 => "RGB8".into(),
            PixelFormat::Bgr8 => "BGR8".into(),
            PixelFormat::Other(code) => format!("PFNC 0x{code:08x}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_known_code_is_named_as_the_pixel_format_feature_names_it() {
        for (code, name) in [
            (0x0108_0001, "Mono8"),
            (0x0110_0005, "Mono12"),
            (0x0108_0009, "BayerRG8"),
            (0x0108_000b, "BayerBG8"),
            (0x0110_0010, "BayerGR12"),
            (0x0218_0014, "RGB8"),
            (0x010c_0006, "Mono12Packed"),
            (0x010c_0047, "Mono12p"),
            (0x010a_0046, "Mono10p"),
            (0x010c_002b, "BayerRG12Packed"),
            (0x010a_0058, "BayerRG10p"),
        ] {
            assert_eq!(PixelFormat::from_code(code).name(), name);
        }
        assert_eq!(PixelFormat::from_code(7).name(), "PFNC 0x00000007");
    }
}
