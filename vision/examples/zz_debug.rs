use opencv::prelude::*;
use rovis_vision::reconstruct::reconstruct;
use rovis_vision::segment::*;
use rovis_vision::sim::*;
fn main() {
    let seed: u64 = std::env::args().nth(1).unwrap().parse().unwrap();
    let name = std::env::args().nth(2).unwrap();
    let layout = Layout::seeded(seed);
    let light = Illumination {
        illuminance_lux: std::env::args()
            .nth(3)
            .map_or(200.0, |v| v.parse().unwrap()),
        color_temperature_k: std::env::args()
            .nth(4)
            .map_or(6500.0, |v| v.parse().unwrap()),
    };
    let mut cam = SyntheticStereoCamera::with_layout(
        StereoRig::default(),
        light,
        PanTilt {
            pan_deg: 0.0,
            tilt_deg: 15.0,
        },
        1,
        &layout,
    )
    .unwrap();
    let pair = cam.render(1).unwrap();
    let classifier = ShapeClassifier::new(built_in_references(), DEFAULT_NOISE_DISTANCE);
    for o in cam.ground_truth().unwrap() {
        if o.name != name {
            continue;
        }
        let bbox = o.left_bbox.unwrap();
        let roi = expand_within(bbox, 25, 1024, 768);
        println!("truth {:?} bbox {:?} pos {:?}", o.class, bbox, o.position_m);
        for p in &o.points {
            println!("  {} L {:?} R {:?}", p.name, p.left_px, p.right_px);
        }
        let seg = segment(&pair.left, roi, &SegmentParams::default()).unwrap();
        for c in &seg.candidates {
            let v = classifier.classify(&ShapeFeatures::of(&c.object));
            println!(
                "  cand {:?} {:?} d {:.2}",
                c.object.bbox, v.class, v.distance
            );
        }
        let r = reconstruct(
            &pair.left,
            &pair.right,
            cam.calibration(),
            roi,
            &SegmentParams::default(),
            &classifier,
        )
        .unwrap();
        for f in &r.objects {
            println!(
                "  found {:?} {:?} right {:?} pos {:?} sigma {:.4}",
                f.class, f.left.object.bbox, f.right_bbox, f.position_m, f.depth_sigma_m
            );
            for p in &f.points {
                println!("    {} L {:?} R {:?}", p.name, p.left, p.right);
            }
        }
        for u in &r.unmatched {
            println!(
                "  unmatched {:?} {:?} {}",
                u.class, u.left.object.bbox, u.reason
            );
        }
    }
}
