//! The real Waymo frame: its panoptic labels become the object masks, associated with the 3D
//! labels through the calibration.
#![allow(clippy::unwrap_used, missing_docs)]

use ringaug_decode::{FrameReader, ReaderOptions};
use ringaug_decompose::build::MapCache;
use ringaug_decompose::{Stages, process_frame};
use std::path::PathBuf;

fn sample() -> PathBuf {
    std::env::var("RINGAUG_SAMPLE").map(PathBuf::from).unwrap_or_else(|_| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/pvps_data_one_frame.tfrecord")
    })
}

#[test]
fn panoptic_segments_are_associated_with_the_3d_labels() {
    let frame = FrameReader::open(&sample(), ReaderOptions::default()).unwrap().next().unwrap().unwrap();
    let p = process_frame(&frame, 0, &Stages::default(), &MapCache::default()).unwrap();
    assert!(p.ground.fallback, "the sample has no LiDAR: the ground must be the flagged fallback");
    let mut pairs = 0;
    for c in &p.cameras {
        assert_eq!(c.raw.cam.width_px, 800);
        let ids: std::collections::BTreeSet<u16> =
            c.raw.ids.data.iter().copied().filter(|v| *v != 0).collect();
        eprintln!("{}: {} labelled objects masked from Waymo's panoptic labels", c.raw.name, ids.len());
        pairs += ids.len();
    }
    assert!(pairs >= 15, "only {pairs} (object, camera) masks");
}

/// One to one: no label that has a segment of its class mostly inside its projected hull is
/// left without a mask while such a segment went to no label (two pedestrians side by side each
/// get their own segment).
#[test]
fn every_label_with_a_free_segment_of_its_class_gets_one() {
    use ringaug_decompose::masks::{in_hull, projected_hull, projected_rect, semantic_matches};
    use ringaug_decompose::rectify::{RectifyMap, decode_for, working_camera};
    let frame = FrameReader::open(&sample(), ReaderOptions::default()).unwrap().next().unwrap().unwrap();
    let p = process_frame(&frame, 0, &Stages::default(), &MapCache::default()).unwrap();
    let movable: Vec<&ringaug_decode::Label3d> =
        frame.labels.iter().filter(|l| l.class.is_movable()).collect();
    let (mut eligible, mut masked, mut failures) = (0, 0, Vec::new());
    for (view, c) in frame.cameras.values().zip(&p.cameras) {
        let Some(pan) = &view.panoptic else { continue };
        let target = working_camera(&view.model, 800);
        let (_, model) = decode_for(view, &target).unwrap();
        let labels = image::load_from_memory(&pan.png).unwrap().into_luma16();
        let (pw, ph) = (labels.width() as usize, labels.height() as usize);
        let map = RectifyMap::new(&model, &target);
        let seg = map.apply_nearest_u16(labels.as_raw(), pw, ph, pw as f64 / f64::from(model.width_px));
        let divisor = u16::try_from(pan.divisor).unwrap();
        let w = c.raw.ids.width;
        let mut totals = std::collections::BTreeMap::<u16, usize>::new();
        for v in seg.iter().filter(|v| !v.is_multiple_of(divisor)) {
            *totals.entry(*v).or_default() += 1;
        }
        for (k, l) in movable.iter().enumerate() {
            let (Some(hull), Some((u0, v0, u1, v1))) =
                (projected_hull(&c.raw.cam, &l.box3), projected_rect(&c.raw.cam, &l.box3))
            else {
                continue;
            };
            let mut inside = std::collections::BTreeMap::<u16, usize>::new();
            for r in v0..v1.min(c.raw.ids.height) {
                for col in u0..u1.min(w) {
                    let v = seg[r * w + col];
                    if in_hull(&hull, col as f64 + 0.5, r as f64 + 0.5)
                        && !v.is_multiple_of(divisor)
                        && semantic_matches(l.class, v / divisor)
                    {
                        *inside.entry(v).or_default() += 1;
                    }
                }
            }
            let candidates: Vec<u16> =
                inside.iter().filter(|(s, n)| 2 * **n >= totals[*s]).map(|(s, _)| *s).collect();
            if candidates.is_empty() {
                continue;
            }
            eligible += 1;
            let id = (k + 1) as u16;
            if c.raw.ids.data.contains(&id) {
                masked += 1;
                continue;
            }
            // Without a mask, each of its candidate segments must have gone to another label, and
            // to one that holds no other segment (cyclists hold rider and bicycle).
            for s in candidates {
                let owners: std::collections::BTreeSet<u16> = (0..seg.len())
                    .filter(|i| seg[*i] == s)
                    .map(|i| c.raw.ids.data[i])
                    .filter(|m| *m != 0)
                    .collect();
                if owners.is_empty() {
                    failures.push(format!(
                        "{}: label {k} ({}) lacks a mask but segment {s} went to no label",
                        c.raw.name, l.id
                    ));
                }
                for o in owners {
                    let held: std::collections::BTreeSet<u16> = (0..seg.len())
                        .filter(|i| c.raw.ids.data[*i] == o && !seg[*i].is_multiple_of(divisor))
                        .map(|i| seg[i])
                        .collect();
                    let owner = movable[usize::from(o) - 1];
                    if held.len() > 1 && owner.class != ringaug_decode::ObjectClass::Cyclist {
                        failures.push(format!(
                            "{}: label {k} ({}) lacks a mask while label {} holds {} segments",
                            c.raw.name,
                            l.id,
                            o - 1,
                            held.len()
                        ));
                    }
                }
            }
        }
    }
    eprintln!(
        "{eligible} (label, camera) pairs with a segment of their class mostly inside their projection; {masked} masked"
    );
    assert!(eligible > 20);
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Redraws `docs/img/real_front_left_masks.png`: FRONT_LEFT rectified to the working pinhole,
/// each label's mask tinted in its own colour. Run with `-- --ignored` to refresh the picture.
#[test]
#[ignore]
fn readme_picture_of_the_panoptic_masks() {
    let frame = FrameReader::open(&sample(), ReaderOptions::default()).unwrap().next().unwrap().unwrap();
    let p = process_frame(&frame, 0, &Stages::default(), &MapCache::default()).unwrap();
    let c = p.cameras.iter().find(|c| c.raw.name == ringaug_decode::CameraName::FrontLeft).unwrap();
    let mut img = c.raw.rgb.clone();
    for (i, px) in img.chunks_exact_mut(3).enumerate() {
        let id = c.raw.ids.data[i];
        if id == 0 {
            continue;
        }
        // A well-spread hue per id.
        let h = (f64::from(id) * 0.618_034).fract() * 6.0;
        let x = (1.0 - ((h % 2.0) - 1.0).abs()) * 255.0;
        let tint = match h as u32 {
            0 => [255.0, x, 0.0],
            1 => [x, 255.0, 0.0],
            2 => [0.0, 255.0, x],
            3 => [0.0, x, 255.0],
            4 => [x, 0.0, 255.0],
            _ => [255.0, 0.0, x],
        };
        for (c, t) in px.iter_mut().zip(tint) {
            *c = (0.45 * f64::from(*c) + 0.55 * t) as u8;
        }
    }
    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/img/real_front_left_masks.png");
    let bytes = ringaug_decode::encode::png_rgb(
        c.raw.cam.width_px,
        c.raw.cam.height_px,
        &img,
        ringaug_decode::encode::PngLevel::Default,
    )
    .unwrap();
    std::fs::write(out, bytes).unwrap();
}

#[test]
fn an_imported_image_of_another_size_is_a_named_error() {
    let frame = FrameReader::open(&sample(), ReaderOptions::default()).unwrap().next().unwrap().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let seg = dir.path().join(&frame.segment);
    std::fs::create_dir_all(&seg).unwrap();
    for name in frame.cameras.keys() {
        image::RgbImage::new(4, 3).save(seg.join(format!("000000_{name}.png"))).unwrap();
    }
    let mut stages = Stages::default();
    stages.build.import.inpainted = Some(dir.path().to_path_buf());
    let e = process_frame(&frame, 0, &stages, &MapCache::default()).err().unwrap();
    assert!(e.contains("4x3 does not match the working size") && e.contains("000000_"), "{e}");
}
