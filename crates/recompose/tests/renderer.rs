//! The object renderer alone, against the synthetic world's truth: a synthetic object's *true*
//! point model (its mask pixels with the true depth, in every working camera that sees it) is
//! moved to new poses and rendered; the truth is the world's renderer drawing the moved object.
//! The paper's splat + 3×3 dilation is measured side by side on the same poses.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::*;
use ringaug_core::CameraRgbd;
use ringaug_db::{ModelParams, ObjectModel};
use ringaug_decompose::objects::{CameraContribution, build_model};
use ringaug_geometry::{Box3, DVec3, Point3, Rigid3, Vehicle, World as WorldFrame, normalize_angle};
use ringaug_recompose::raster::{
    LOD_MAX_FOOTPRINT_PX, ObjectLevels, RasterParams, render_object, render_object_lod,
    render_object_reference,
};
use ringaug_synth::{PlacedObject, World};
use std::collections::BTreeMap;

const SEED: u64 = 11;
/// Instance id of the object in truth renders.
const ID: u16 = 1;

/// The world with the vehicle frame of frame 0 as its own frame: the object in vehicle
/// coordinates, rendered by the world renderer with the identity pose.
fn as_world(b: &Box3) -> Box3<WorldFrame> {
    Box3 {
        center: Point3::from_coords(b.center.coords),
        length: b.length,
        width: b.width,
        height: b.height,
        heading: b.heading,
    }
}

fn placed(o: &PlacedObject, b: &Box3) -> PlacedObject {
    PlacedObject { instance: ID, box3: as_world(b), ..o.clone() }
}

/// The true point model of `o` (box `b`, vehicle frame) from every working camera.
fn true_model(o: &PlacedObject, b: &Box3) -> ObjectModel {
    let cams = working_cameras();
    let pose = Rigid3::<WorldFrame, Vehicle>::identity();
    let renders: Vec<_> = cams.iter().map(|nc| truth_render(&[], &[placed(o, b)], SEED, nc, &pose)).collect();
    let mut views = Vec::new();
    for r in &renders {
        let (w, h) = r.size();
        let mask: Vec<u16> = r.ids.iter().map(|i| u16::from(*i == ID)).collect();
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
        for (i, m) in mask.iter().enumerate() {
            if *m != 0 {
                (x0, y0, x1, y1) = (x0.min(i % w), y0.min(i / w), x1.max(i % w + 1), y1.max(i / w + 1));
            }
        }
        if x1 > x0 {
            let view = CameraRgbd::new(r.name, r.cam, r.rgb.clone(), r.depth.to_vec(), mask);
            views.push((view, (x0, y0, x1, y1)));
        }
    }
    let contributions: Vec<CameraContribution<'_>> = views
        .iter()
        .enumerate()
        .map(|(i, (view, rect))| CameraContribution { camera: i as u8, view, rect: *rect })
        .collect();
    build_model(
        1,
        b,
        &contributions,
        &[],
        5,
        3,
        &ModelParams { edge_clean_px: 0, edge_colour_px: 0, ..ModelParams::default() },
    )
}

/// The source box rotated about the vehicle z axis by `angle` (view-consistent: the yaw turns
/// with the bearing) and its BEV range scaled by `factor`.
fn moved(b: &Box3, angle: f64, factor: f64) -> Box3 {
    let c = b.center.coords;
    let (s, co) = angle.sin_cos();
    let xy = DVec3::new(co * c.x - s * c.y, s * c.x + co * c.y, 0.0) * factor;
    Box3 { center: Point3::new(xy.x, xy.y, c.z), heading: normalize_angle(b.heading + angle), ..*b }
}

/// The rotation that puts the object's centre on the seam of its main camera with a neighbour:
/// the image edge of that camera nearest to the object, at the object's range.
fn seam_angle(b: &Box3, main: &ringaug_geometry::PinholeCamera) -> f64 {
    let c = b.center.coords;
    let r = c.truncate().length();
    let px = main.project(b.center).unwrap();
    let edge_u = if px.u < f64::from(main.width_px) / 2.0 { 0.0 } else { f64::from(main.width_px) };
    let ray = main.vehicle_from_camera.rotation()
        * main.unproject(ringaug_geometry::Pixel::new(edge_u, main.intrinsics.c_y_px), 1.0).coords;
    let origin = main.vehicle_from_camera.translation();
    // Point on the edge ray at BEV range r from the vehicle origin (solve |o + t d|_xy = r).
    let (o, d) = (origin.truncate(), ray.truncate().normalize());
    let t = -o.dot(d) + (o.dot(d).powi(2) - o.length_squared() + r * r).max(0.0).sqrt();
    let p = o + d * t;
    normalize_angle(p.y.atan2(p.x) - c.y.atan2(c.x))
}

struct Pair {
    kind: &'static str,
    iou: f64,
    psnr: f64,
    ref_iou: f64,
    ref_psnr: f64,
    lod_iou: f64,
    lod_psnr: f64,
}

#[test]
fn mesh_renderer_matches_the_true_render_of_moved_objects() {
    let world = World::generate(SEED, 0.2);
    let t = 0.05;
    let vehicle_from_world = world.world_from_vehicle(t).inverse();
    let cams = working_cameras();
    let pose = Rigid3::<WorldFrame, Vehicle>::identity();
    // Objects 8–30 m away in front of the rig whose boxes project into some camera: up to 3 of
    // each kind, in world order.
    let mut chosen: BTreeMap<&str, usize> = BTreeMap::new();
    let mut objects = Vec::new();
    for o in world.objects_at(t) {
        let wb = &o.box3;
        let b = wb.transformed(&vehicle_from_world);
        let r = b.center.coords.truncate().length();
        if !(8.0..30.0).contains(&r) || b.center.x() < 2.0 {
            continue;
        }
        let n = chosen.entry(o.kind.as_str()).or_default();
        if *n < 3 {
            *n += 1;
            objects.push((o, b));
        }
    }
    assert!(objects.len() >= 8, "{} objects", objects.len());
    let params = RasterParams::default();
    let mut pairs: Vec<Pair> = Vec::new();
    for (o, b) in &objects {
        let model = true_model(o, b);
        assert!(!model.triangles.is_empty());
        // The levels of detail recomposition renders from (as the database loader makes them).
        let levels = ObjectLevels::new(model.clone(), ModelParams::default());
        // The camera with most of the object, for the seam pose.
        let main = cams.iter().max_by_key(|nc| {
            let r = truth_render(&[], &[placed(o, b)], SEED, nc, &pose);
            r.ids.iter().filter(|i| **i == ID).count()
        });
        let seam = seam_angle(b, &main.unwrap().1);
        let poses: [(&str, f64, f64); 6] = [
            ("range x0.8", 0.0, 0.8),
            ("range x1.2", 0.0, 1.2),
            ("range x1.5", 0.0, 1.5),
            ("bearing +15 deg", 15f64.to_radians(), 1.0),
            ("bearing -15 deg", -15f64.to_radians(), 1.0),
            ("across a seam", seam, 1.0),
        ];
        for (kind, angle, factor) in poses {
            let nb = moved(b, angle, factor);
            let truth_obj = placed(o, &nb);
            for nc in &cams {
                let cam = &nc.1;
                let truth = truth_render(&[], std::slice::from_ref(&truth_obj), SEED, nc, &pose);
                let (w, h) = (cam.width_px as usize, cam.height_px as usize);
                let tm: Vec<bool> = truth.ids.iter().map(|i| *i == ID).collect();
                let camera_from_box = cam.camera_from_vehicle() * nb.frame_from_box();
                let ours = render_object(&model, cam, &camera_from_box, &params);
                let reference = render_object_reference(&model, cam, &camera_from_box, &params);
                let lod = render_object_lod(&levels, cam, &camera_from_box, &params, LOD_MAX_FOOTPRINT_PX);
                let (lm, lc) = mask_of(lod.as_ref(), w, h);
                let (om, oc) = mask_of(ours.as_ref(), w, h);
                let (rm, rc) = mask_of(reference.as_ref(), w, h);
                let n_true = tm.iter().filter(|m| **m).count();
                let n_ours = om.iter().filter(|m| **m).count();
                if n_true.max(n_ours) < 50 {
                    continue;
                }
                let grey = [128u8; 3];
                let truth_c = |i: usize| {
                    if tm[i] { [truth.rgb[i * 3], truth.rgb[i * 3 + 1], truth.rgb[i * 3 + 2]] } else { grey }
                };
                let union = |m: &[bool]| -> Vec<usize> { (0..w * h).filter(|i| tm[*i] || m[*i]).collect() };
                pairs.push(Pair {
                    kind,
                    iou: iou(&tm, &om).unwrap(),
                    psnr: psnr(union(&om).into_iter(), |i| if om[i] { oc[i] } else { grey }, truth_c),
                    ref_iou: iou(&tm, &rm).unwrap(),
                    ref_psnr: psnr(union(&rm).into_iter(), |i| if rm[i] { rc[i] } else { grey }, truth_c),
                    lod_iou: iou(&tm, &lm).unwrap(),
                    lod_psnr: psnr(union(&lm).into_iter(), |i| if lm[i] { lc[i] } else { grey }, truth_c),
                });
            }
        }
    }
    let col = |f: fn(&Pair) -> f64, only: Option<&str>| -> Vec<f64> {
        pairs.iter().filter(|p| only.is_none_or(|k| p.kind == k)).map(f).collect()
    };
    eprintln!(
        "renderer alone, {} objects, {} (object, pose, camera) pairs with ≥ 50 true or rendered pixels:",
        objects.len(),
        pairs.len()
    );
    for kind in [
        None,
        Some("range x0.8"),
        Some("range x1.2"),
        Some("range x1.5"),
        Some("bearing +15 deg"),
        Some("bearing -15 deg"),
        Some("across a seam"),
    ] {
        eprintln!(
            "  {:<16} mesh+footprints IoU {} | union PSNR {}\n  {:<16} paper splat+3x3  IoU {} | union PSNR {}\n  {:<16} levels of detail IoU {} | union PSNR {}",
            kind.unwrap_or("all poses"),
            summary(&col(|p| p.iou, kind)),
            summary(&col(|p| p.psnr, kind)),
            "",
            summary(&col(|p| p.ref_iou, kind)),
            summary(&col(|p| p.ref_psnr, kind)),
            "",
            summary(&col(|p| p.lod_iou, kind)),
            summary(&col(|p| p.lod_psnr, kind)),
        );
    }
    let (iou_m, psnr_m) = (median(&col(|p| p.iou, None)), median(&col(|p| p.psnr, None)));
    let (ref_iou, ref_psnr) = (median(&col(|p| p.ref_iou, None)), median(&col(|p| p.ref_psnr, None)));
    assert!(pairs.len() >= 40, "{} pairs", pairs.len());
    assert!(iou_m >= 0.97, "median IoU {iou_m}");
    assert!(psnr_m >= 27.0, "median union PSNR {psnr_m}");
    assert!(
        ref_iou < iou_m && ref_psnr < psnr_m,
        "paper's recipe {ref_iou} / {ref_psnr} vs ours {iou_m} / {psnr_m}"
    );
    // What samples actually render (coarser levels where a source pixel is smaller than a
    // target pixel) meets the same bars.
    let (lod_iou, lod_psnr) = (median(&col(|p| p.lod_iou, None)), median(&col(|p| p.lod_psnr, None)));
    assert!(lod_iou >= 0.97 && lod_psnr >= 27.0, "levels of detail: median IoU {lod_iou}, PSNR {lod_psnr}");
    // The tail: no pair collapses.
    let p10 = quantile(&col(|p| p.iou, None), 0.1);
    assert!(p10 >= 0.90, "p10 IoU {p10}");
}
