use opencv::core::{CV_8UC3, Mat, Rect, Scalar};

use super::*;

#[test]
fn png_round_trips_exactly_and_raw_has_no_padding() {
    let mut image =
        Mat::new_rows_cols_with_default(4, 5, CV_8UC3, Scalar::new(10.0, 20.0, 30.0, 0.0)).unwrap();
    *image.at_2d_mut::<opencv::core::Vec3b>(1, 2).unwrap() = opencv::core::Vec3b::from([1, 2, 3]);
    let png = encode(&image, ImageFormat::Png).unwrap();
    let decoded = imgcodecs::imdecode(&Vector::from_slice(&png), imgcodecs::IMREAD_COLOR).unwrap();
    assert_eq!(decoded.data_bytes().unwrap(), image.data_bytes().unwrap());

    let view = Mat::roi(&image, Rect::new(1, 1, 3, 2)).unwrap();
    let raw = encode(&view, ImageFormat::Raw).unwrap();
    assert_eq!(raw.len(), 3 * 2 * 3);
    assert_eq!(&raw[3..6], &[1, 2, 3]);
}

#[test]
fn decodes_files_and_refuses_bombs_garbage_and_wrong_raw_sizes() {
    let image =
        Mat::new_rows_cols_with_default(30, 40, CV_8UC3, Scalar::new(1.0, 2.0, 3.0, 0.0)).unwrap();
    for format in [ImageFormat::Png, ImageFormat::Jpeg { quality: 90 }] {
        let decoded = decode(&encode(&image, format).unwrap()).unwrap();
        assert_eq!(
            (decoded.cols(), decoded.rows(), decoded.typ()),
            (40, 30, CV_8UC3)
        );
    }
    let mut bomb = encode(&image, ImageFormat::Png).unwrap();
    bomb[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    bomb[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    let error = decode(&bomb).unwrap_err().to_string();
    assert!(error.contains("100000x100000"), "{error}");
    assert!(decode(b"definitely not an image").is_err());
    let mut truncated = encode(&image, ImageFormat::Png).unwrap();
    truncated.truncate(60);
    assert!(decode(&truncated).is_err());
    assert!(decode(&[]).is_err());
    let raw = from_raw(&[7u8; 4 * 3 * 3], 4, 3, RawLayout::Bgr8).unwrap();
    assert_eq!((raw.cols(), raw.rows()), (4, 3));
    let error = from_raw(&[7u8; 10], 4, 3, RawLayout::Gray8)
        .unwrap_err()
        .to_string();
    assert!(error.contains("needs 12 bytes"), "{error}");
    assert!(from_raw(&[], 0, 3, RawLayout::Gray8).is_err());
}

#[test]
fn rejects_float_images() {
    let image =
        Mat::new_rows_cols_with_default(2, 2, opencv::core::CV_32FC3, Scalar::all(0.0)).unwrap();
    assert!(matches!(
        encode(&image, ImageFormat::Png),
        Err(VisionError::UnsupportedImage { .. })
    ));
}

/// The bypass that was reported: a TEM marker (which has no length) followed by a COM. A
/// walk that reads a length after every marker jumps 64 KiB ahead to a fake 16x16 frame
/// header, while libjpeg decodes the real frame; the check must see the real size.
#[test]
fn a_fake_frame_header_behind_a_lengthless_marker_does_not_hide_the_real_size() {
    let image = Mat::new_rows_cols_with_default(48, 64, CV_8UC3, Scalar::all(90.0)).unwrap();
    let real = encode(&image, ImageFormat::Jpeg { quality: 90 }).unwrap();
    let mut crafted = vec![0xFF, 0xD8, 0xFF, 0x01, 0xFF, 0xFE, 0x00, 0x04, b'h', b'i'];
    crafted.extend_from_slice(&real[2..]);
    crafted.resize(2 + 2 + 0xFFFE, 0);
    crafted.extend_from_slice(&fake_frame_header(16, 16));
    let decoded =
        imgcodecs::imdecode(&Vector::from_slice(&crafted), imgcodecs::IMREAD_COLOR).unwrap();
    assert_eq!((decoded.cols(), decoded.rows()), (64, 48));
    assert_eq!(encoded_dimensions(&crafted), Some((64, 48)));
}

/// A baseline frame header (SOF0) of one grey component.
fn fake_frame_header(width: u16, height: u16) -> Vec<u8> {
    let mut header = vec![0xFF, 0xC0, 0x00, 0x0B, 0x08];
    header.extend_from_slice(&height.to_be_bytes());
    header.extend_from_slice(&width.to_be_bytes());
    header.extend_from_slice(&[0x01, 0x01, 0x11, 0x00]);
    header
}

/// What may stand between SOI and a real JPEG's own markers.
#[derive(Debug, Clone)]
enum Inserted {
    Tem,
    Restart(u8),
    Fill(usize),
    Garbage(Vec<u8>),
    Comment(Vec<u8>),
    App(u8, Vec<u8>),
    FrameHeader(u16, u16),
    Raw(Vec<u8>),
}

impl Inserted {
    fn bytes(&self) -> Vec<u8> {
        let segment = |marker: u8, data: &[u8]| {
            let mut bytes = vec![0xFF, marker];
            bytes.extend_from_slice(&((data.len() + 2) as u16).to_be_bytes());
            bytes.extend_from_slice(data);
            bytes
        };
        match self {
            Inserted::Tem => vec![0xFF, 0x01],
            Inserted::Restart(n) => vec![0xFF, 0xD0 + n % 8],
            Inserted::Fill(count) => vec![0xFF; *count],
            Inserted::Garbage(bytes) => bytes
                .iter()
                .map(|b| if *b == 0xFF { 0 } else { *b })
                .collect(),
            Inserted::Comment(data) => segment(0xFE, data),
            Inserted::App(n, data) => segment(0xE0 + n % 16, data),
            Inserted::FrameHeader(width, height) => fake_frame_header(*width, *height),
            Inserted::Raw(bytes) => bytes.clone(),
        }
    }
}

fn inserted() -> impl proptest::strategy::Strategy<Value = Inserted> {
    use proptest::prelude::*;
    let fake_sof_inside = (1u16..64, 1u16..64).prop_map(|(w, h)| fake_frame_header(w, h));
    prop_oneof![
        Just(Inserted::Tem),
        any::<u8>().prop_map(Inserted::Restart),
        (1usize..4).prop_map(Inserted::Fill),
        proptest::collection::vec(any::<u8>(), 1..6).prop_map(Inserted::Garbage),
        proptest::collection::vec(any::<u8>(), 0..12).prop_map(Inserted::Comment),
        fake_sof_inside.clone().prop_map(Inserted::Comment),
        (any::<u8>(), proptest::collection::vec(any::<u8>(), 0..12))
            .prop_map(|(n, data)| Inserted::App(n, data)),
        (1u16..64, 1u16..64).prop_map(|(w, h)| Inserted::FrameHeader(w, h)),
        proptest::collection::vec(any::<u8>(), 1..8).prop_map(Inserted::Raw),
    ]
}

proptest::proptest! {
    #![proptest_config(proptest::test_runner::Config { cases: 300, ..Default::default() })]

    /// For any marker sequence in front of a real JPEG's markers, the size the check reads
    /// is the size OpenCV decodes to, or OpenCV refuses the file.
    #[test]
    fn the_checked_size_is_the_decoded_size(insertions in proptest::collection::vec(inserted(), 0..6)) {
        let image = Mat::new_rows_cols_with_default(24, 40, CV_8UC3, Scalar::all(120.0)).unwrap();
        let real = encode(&image, ImageFormat::Jpeg { quality: 80 }).unwrap();
        let mut bytes = vec![0xFF, 0xD8];
        for insertion in &insertions {
            bytes.extend(insertion.bytes());
        }
        bytes.extend_from_slice(&real[2..]);
        let decoded = imgcodecs::imdecode(&Vector::from_slice(&bytes), imgcodecs::IMREAD_COLOR);
        if let Ok(decoded) = decoded && !decoded.empty() {
            proptest::prop_assert_eq!(
                encoded_dimensions(&bytes),
                Some((decoded.cols() as u32, decoded.rows() as u32)),
                "{:?}", insertions
            );
        }
    }
}

/// CRC-32 (ISO 3309) of a PNG chunk's type and data, as its trailer holds it.
fn png_crc(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for byte in bytes {
        crc ^= u32::from(*byte);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                0xEDB8_8320 ^ (crc >> 1)
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn png_chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut chunk = (data.len() as u32).to_be_bytes().to_vec();
    chunk.extend_from_slice(kind);
    chunk.extend_from_slice(data);
    let mut covered = kind.to_vec();
    covered.extend_from_slice(data);
    chunk.extend_from_slice(&png_crc(&covered).to_be_bytes());
    chunk
}

/// What is done to a real PNG's chunks.
#[derive(Debug, Clone)]
enum PngChange {
    /// IHDR claims another size, with its CRC made right (or left wrong).
    Size {
        width: u32,
        height: u32,
        fix_crc: bool,
    },
    /// A chunk (a text, an unknown ancillary one, a second IHDR) before or after IHDR.
    Chunk {
        kind: [u8; 4],
        data: Vec<u8>,
        before_ihdr: bool,
    },
    /// The file cut short.
    Truncate(usize),
}

fn png_change() -> impl proptest::strategy::Strategy<Value = PngChange> {
    use proptest::prelude::*;
    let kind = prop_oneof![
        Just(*b"tEXt"),
        Just(*b"zzZz"),
        Just(*b"IHDR"),
        Just(*b"IEND")
    ];
    prop_oneof![
        (1u32..80, 1u32..80, any::<bool>()).prop_map(|(width, height, fix_crc)| {
            PngChange::Size {
                width,
                height,
                fix_crc,
            }
        }),
        (
            kind,
            proptest::collection::vec(any::<u8>(), 0..16),
            any::<bool>()
        )
            .prop_map(|(kind, data, before_ihdr)| PngChange::Chunk {
                kind,
                data,
                before_ihdr
            }),
        (1usize..200).prop_map(PngChange::Truncate),
    ]
}

/// A real 40x24 PNG with `changes` applied.
fn changed_png(changes: &[PngChange]) -> Vec<u8> {
    let image = Mat::new_rows_cols_with_default(24, 40, CV_8UC3, Scalar::all(90.0)).unwrap();
    let mut bytes = encode(&image, ImageFormat::Png).unwrap();
    // Signature (8), then IHDR: length (4), type (4), 13 bytes of data, CRC (4).
    const IHDR_END: usize = 8 + 4 + 4 + 13 + 4;
    for change in changes {
        match change {
            PngChange::Size {
                width,
                height,
                fix_crc,
            } if bytes.len() >= IHDR_END => {
                bytes[16..20].copy_from_slice(&width.to_be_bytes());
                bytes[20..24].copy_from_slice(&height.to_be_bytes());
                if *fix_crc {
                    let crc = png_crc(&bytes[12..29]);
                    bytes[29..33].copy_from_slice(&crc.to_be_bytes());
                }
            }
            PngChange::Chunk {
                kind,
                data,
                before_ihdr,
            } => {
                let at = if *before_ihdr {
                    8
                } else {
                    IHDR_END.min(bytes.len())
                };
                bytes.splice(at..at, png_chunk(kind, data));
            }
            // A size change after a cut that took IHDR away has nothing to change.
            PngChange::Size { .. } => {}
            PngChange::Truncate(cut) => bytes.truncate(bytes.len().saturating_sub(*cut).max(8)),
        }
    }
    bytes
}

/// The property below has teeth: a header that claims another size (with its CRC right)
/// is what libpng decodes by, so a check reading the wrong bytes would be caught.
#[test]
fn a_png_decodes_at_the_size_its_header_claims() {
    let bytes = changed_png(&[PngChange::Size {
        width: 20,
        height: 12,
        fix_crc: true,
    }]);
    let decoded =
        imgcodecs::imdecode(&Vector::from_slice(&bytes), imgcodecs::IMREAD_COLOR).unwrap();
    assert_eq!((decoded.cols(), decoded.rows()), (20, 12));
    assert_eq!(encoded_dimensions(&bytes), Some((20, 12)));
}

proptest::proptest! {
    #![proptest_config(proptest::test_runner::Config { cases: 300, ..Default::default() })]

    /// For any of these changes to a real PNG, a size the check reads is the size OpenCV
    /// decodes to (or OpenCV refuses the file); the check may refuse what libpng would
    /// take, never the other way round. Found so: libpng decodes a file with an unknown
    /// ancillary chunk before IHDR, which the check refuses (IHDR must come first, as the
    /// PNG specification says); refusing is the safe side.
    #[test]
    fn the_checked_png_size_is_the_decoded_size(changes in proptest::collection::vec(png_change(), 0..4)) {
        let bytes = changed_png(&changes);
        let decoded = imgcodecs::imdecode(&Vector::from_slice(&bytes), imgcodecs::IMREAD_COLOR);
        let claimed = encoded_dimensions(&bytes);
        if let Ok(decoded) = decoded && !decoded.empty() && claimed.is_some() {
            proptest::prop_assert_eq!(
                claimed,
                Some((decoded.cols() as u32, decoded.rows() as u32)),
                "{:?}", changes
            );
        }
    }
}

#[test]
fn a_bayer_mosaic_of_each_cell_comes_back_in_its_colours() {
    // Four flat quadrants: demosaicing reproduces a flat colour exactly away from the edges.
    let colours = [
        [30u8, 60, 200],
        [40, 180, 50],
        [210, 70, 20],
        [120, 120, 120],
    ];
    let mut image = Mat::new_rows_cols_with_default(16, 20, CV_8UC3, Scalar::all(0.0)).unwrap();
    let quadrant = |row: i32, column: i32| usize::from(row >= 8) * 2 + usize::from(column >= 10);
    for row in 0..16 {
        for column in 0..20 {
            *image.at_2d_mut::<opencv::core::Vec3b>(row, column).unwrap() =
                opencv::core::Vec3b::from(colours[quadrant(row, column)]);
        }
    }
    for pattern in [
        BayerPattern::Rggb,
        BayerPattern::Bggr,
        BayerPattern::Grbg,
        BayerPattern::Gbrg,
    ] {
        let mosaic = to_bayer(&image, pattern).unwrap();
        // The cell as its name says it, from the top-left pixel: (0,0), (1,0), (0,1), (1,1).
        let first = colours[0];
        let named: [u8; 4] = match pattern {
            BayerPattern::Rggb => [first[2], first[1], first[1], first[0]],
            BayerPattern::Bggr => [first[0], first[1], first[1], first[2]],
            BayerPattern::Grbg => [first[1], first[2], first[0], first[1]],
            BayerPattern::Gbrg => [first[1], first[0], first[2], first[1]],
        };
        assert_eq!(
            [mosaic[0], mosaic[1], mosaic[20], mosaic[21]],
            named,
            "{pattern:?}"
        );
        let colour = from_raw(&mosaic, 20, 16, RawLayout::Bayer(pattern)).unwrap();
        assert_eq!(
            (colour.cols(), colour.rows(), colour.typ()),
            (20, 16, CV_8UC3)
        );
        for (row, column) in [(3, 4), (3, 15), (12, 4), (12, 15)] {
            let seen = *colour.at_2d::<opencv::core::Vec3b>(row, column).unwrap();
            assert_eq!(
                seen.0,
                colours[quadrant(row, column)],
                "{pattern:?} at ({column}, {row})"
            );
        }
    }
    let error = from_raw(&[0; 15], 5, 3, RawLayout::Bayer(BayerPattern::Rggb))
        .unwrap_err()
        .to_string();
    assert!(error.contains("must be even"), "{error}");
    let error = from_raw(&[0; 10], 4, 4, RawLayout::Bayer(BayerPattern::Rggb))
        .unwrap_err()
        .to_string();
    assert!(error.contains("needs 16 bytes"), "{error}");
}

#[test]
fn sixteen_bit_pixels_keep_their_top_eight_significant_bits_and_rgb_is_swapped() {
    // Mono12 4095 (full scale) and 16 (1/256 of it); Mono16 0xABCD.
    let mono12: Vec<u8> = [4095u16, 16]
        .iter()
        .flat_map(|word| word.to_le_bytes())
        .collect();
    let image = from_raw(&mono12, 2, 1, RawLayout::Gray16 { bits: 12 }).unwrap();
    let pixels = image.data_bytes().unwrap();
    assert_eq!((pixels[0], pixels[3]), (255, 1));
    let mono16 = 0xABCDu16.to_le_bytes();
    let image = from_raw(&mono16, 1, 1, RawLayout::Gray16 { bits: 16 }).unwrap();
    assert_eq!(image.data_bytes().unwrap()[0], 0xAB);
    let error = from_raw(&mono16, 1, 1, RawLayout::Gray16 { bits: 8 }).unwrap_err();
    assert!(
        error.to_string().contains("9..16 significant bits"),
        "{error}"
    );
    let error = from_raw(&[0; 3], 1, 1, RawLayout::Gray16 { bits: 10 }).unwrap_err();
    assert!(error.to_string().contains("needs 2 bytes"), "{error}");
    let rgb = from_raw(&[10, 20, 30], 1, 1, RawLayout::Rgb8).unwrap();
    assert_eq!(rgb.data_bytes().unwrap(), &[30, 20, 10]);
}

/// Packs samples as the GenICam formats do (written from the standards' definitions, apart
/// from the unpacking under test).
fn pack(samples: &[u16], packing: Packing) -> Vec<u8> {
    match packing {
        Packing::GigE { bits } => {
            let low = bits - 8;
            samples
                .chunks(2)
                .flat_map(|pair| {
                    let (first, second) = (pair[0], pair.get(1).copied().unwrap_or(0));
                    let mask = (1u16 << low) - 1;
                    [
                        (first >> low) as u8,
                        ((first & mask) | (second & mask) << 4) as u8,
                        (second >> low) as u8,
                    ]
                })
                .collect()
        }
        Packing::Lsb { bits } => {
            let mut out = vec![0u8; (samples.len() * usize::from(bits)).div_ceil(8)];
            for (index, sample) in samples.iter().enumerate() {
                for bit in 0..usize::from(bits) {
                    if sample >> bit & 1 == 1 {
                        let at = index * usize::from(bits) + bit;
                        out[at / 8] |= 1 << (at % 8);
                    }
                }
            }
            out
        }
    }
}

#[test]
fn packed_ten_and_twelve_bit_pixels_read_as_their_unpacked_words_do() {
    // A 6x4 mosaic of varied samples: every packing gives the image its 16-bit words give.
    for packing in [
        Packing::GigE { bits: 12 },
        Packing::GigE { bits: 10 },
        Packing::Lsb { bits: 12 },
        Packing::Lsb { bits: 10 },
    ] {
        let bits = match packing {
            Packing::GigE { bits } | Packing::Lsb { bits } => bits,
        };
        let samples: Vec<u16> = (0..24u16)
            .map(|index| (index * 977 + 13) % (1 << bits))
            .collect();
        let words: Vec<u8> = samples.iter().flat_map(|word| word.to_le_bytes()).collect();
        let packed = pack(&samples, packing);
        for (packed_layout, words_layout) in [
            (
                RawLayout::GrayPacked { packing },
                RawLayout::Gray16 { bits },
            ),
            (
                RawLayout::BayerPacked {
                    pattern: BayerPattern::Rggb,
                    packing,
                },
                RawLayout::Bayer16 {
                    pattern: BayerPattern::Rggb,
                    bits,
                },
            ),
        ] {
            let from_packed = from_raw(&packed, 6, 4, packed_layout).unwrap();
            let from_words = from_raw(&words, 6, 4, words_layout).unwrap();
            assert_eq!(
                from_packed.data_bytes().unwrap(),
                from_words.data_bytes().unwrap(),
                "{packed_layout:?}"
            );
        }
        // The first pixel's top 8 bits, exactly.
        let grey = from_raw(&packed, 6, 4, RawLayout::GrayPacked { packing }).unwrap();
        assert_eq!(
            u16::from(grey.data_bytes().unwrap()[0]),
            samples[0] >> (bits - 8)
        );
        let error = from_raw(&packed[1..], 6, 4, RawLayout::GrayPacked { packing }).unwrap_err();
        assert!(error.to_string().contains("needs"), "{error}");
    }
    let error = from_raw(
        &[0; 3],
        2,
        1,
        RawLayout::GrayPacked {
            packing: Packing::GigE { bits: 14 },
        },
    )
    .unwrap_err();
    assert!(error.to_string().contains("10 or 12 bits"), "{error}");
}
