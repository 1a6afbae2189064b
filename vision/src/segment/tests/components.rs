//! The run-based labelling against OpenCV's `connectedComponentsWithStats`: the same
//! components with the same area, box and centroid (to the bit), and the same pixels.

use opencv::core::{self, CV_8U, CV_32S, Mat, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use proptest::prelude::*;

use super::super::runs::mask_components;

/// A component as both labellings report it: area, box, centroid, its pixels in its box.
type Found = (u32, Rect, (f64, f64), Vec<u8>);
/// The same, comparable (the centroid's bits) and in a set.
type Comparable = (u32, [i32; 4], [u64; 2], Vec<u8>);

/// OpenCV's components of at least `min_area` pixels: (area, box, centroid, its pixels in
/// its box), largest first, equal areas in label order.
fn opencv_components(mask: &Mat, min_area: i32) -> Vec<Found> {
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    let count = imgproc::connected_components_with_stats(
        mask,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        CV_32S,
    )
    .unwrap();
    let mut found = Vec::new();
    for label in 1..count {
        let stat = |column| *stats.at_2d::<i32>(label, column).unwrap();
        let area = stat(imgproc::CC_STAT_AREA);
        if area < min_area {
            continue;
        }
        let bbox = Rect::new(
            stat(imgproc::CC_STAT_LEFT),
            stat(imgproc::CC_STAT_TOP),
            stat(imgproc::CC_STAT_WIDTH),
            stat(imgproc::CC_STAT_HEIGHT),
        );
        let mut pixels = Mat::default();
        core::compare(
            &Mat::roi(&labels, bbox).unwrap(),
            &Scalar::all(f64::from(label)),
            &mut pixels,
            core::CMP_EQ,
        )
        .unwrap();
        found.push((
            area as u32,
            bbox,
            (
                *centroids.at_2d::<f64>(label, 0).unwrap(),
                *centroids.at_2d::<f64>(label, 1).unwrap(),
            ),
            pixels.try_clone().unwrap().data_bytes().unwrap().to_vec(),
        ));
    }
    found.sort_by_key(|component| std::cmp::Reverse(component.0));
    found
}

fn mask_strategy() -> impl Strategy<Value = Mat> {
    (1usize..40, 1usize..40, 0.05f64..0.8).prop_flat_map(|(rows, columns, density)| {
        proptest::collection::vec(proptest::bool::weighted(density), rows * columns).prop_map(
            move |pixels| {
                let bytes: Vec<u8> = pixels.iter().map(|&on| if on { 255 } else { 0 }).collect();
                Mat::from_slice(&bytes)
                    .unwrap()
                    .reshape(1, rows as i32)
                    .unwrap()
                    .try_clone()
                    .unwrap()
            },
        )
    })
}

/// Components as sets of pixels, to compare regardless of the order of equal areas.
fn as_set(components: Vec<Found>) -> std::collections::BTreeSet<Comparable> {
    components
        .into_iter()
        .map(|(area, bbox, (x, y), pixels)| {
            (
                area,
                [bbox.x, bbox.y, bbox.width, bbox.height],
                [x.to_bits(), y.to_bits()],
                pixels,
            )
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn run_labelling_finds_what_opencv_finds(mask in mask_strategy(), min_area in 1u32..12) {
        let ours: Vec<_> = mask_components(&mask, min_area)
            .unwrap()
            .into_iter()
            .map(|component| {
                let pixels = component.mask().unwrap().data_bytes().unwrap().to_vec();
                (component.area_px, component.bbox, component.centroid, pixels)
            })
            .collect();
        let theirs = opencv_components(&mask, min_area as i32);
        // Largest first in both.
        prop_assert!(ours.windows(2).all(|pair| pair[0].0 >= pair[1].0));
        prop_assert_eq!(as_set(ours), as_set(theirs));
    }
}

#[test]
fn a_mask_of_another_type_is_refused() {
    let wide = Mat::new_rows_cols_with_default(4, 4, core::CV_16U, Scalar::all(1.0)).unwrap();
    assert!(mask_components(&wide, 1).is_err());
    let empty = Mat::new_rows_cols_with_default(4, 4, CV_8U, Scalar::all(0.0)).unwrap();
    assert!(mask_components(&empty, 1).unwrap().is_empty());
}
