//! Recomposition end to end, against the synthetic world's truth: objects from a database built
//! by `ringaug build` on synthetic segments, inserted into other synthetic scenes (raw and
//! empty), compared with the world rendered with the same objects at the same poses; placement
//! over a thousand samples against the true occupancy and ground; determinism; bad input.
#![allow(clippy::unwrap_used, clippy::type_complexity, missing_docs)]

mod common;

use common::fixture::{copy_db, database, pose, world_of};
use common::*;
use rayon::prelude::*;
use ringaug_decode::ObjectClass;
use ringaug_freespace::FreespaceMap;
use ringaug_geometry::{Box3, DVec3, Point3, normalize_angle};
use ringaug_recompose::place::footprint_cells;
use ringaug_recompose::{
    Database, RecomposeConfig, RecomposeError, Recomposer, RigConfig, Sample, SampleKey,
};
use ringaug_synth::{BEV_CELL_M, BEV_CELLS, PlacedObject, bev_occupancy};
use std::collections::BTreeMap;

fn recomposer(cfg: RecomposeConfig) -> Recomposer {
    Recomposer::new(Database::open(&database()).unwrap(), cfg).unwrap()
}

/// The true object behind inserted object `k` of `sample`, placed where the sample put it, in
/// the target world, with instance id `instance`.
fn moved_truth(sample: &Sample, k: usize, instance: u16) -> PlacedObject {
    let o = &sample.objects[k];
    let src = o.source.as_ref().unwrap();
    let src_world = world_of(&src.segment);
    let (t_src, _) = pose(&src_world, src.frame);
    let mover = src_world.objects_at(t_src).into_iter().find(|m| m.id == src.track_id).unwrap();
    let dst_world = world_of(&sample.segment);
    let (_, world_from_vehicle) = pose(&dst_world, sample.frame);
    PlacedObject { instance, box3: box_to_world(&world_from_vehicle, &o.box3), ..mover }
}

struct PairFigure {
    class: ObjectClass,
    range: f64,
    empty: bool,
    /// In an empty scene, standing (in BEV) where one of the removed objects stood.
    on_removed: bool,
    straddles: bool,
    other_camera: bool,
    iou: f64,
    psnr: f64,
    bbox_share: f64,
}

#[test]
fn inserted_objects_match_the_true_render_of_the_moved_objects() {
    // Against the truth at the nominal rig: no rig perturbation.
    let r = recomposer(RecomposeConfig { rig: RigConfig::off(), ..RecomposeConfig::default() });
    let cams = working_cameras();
    // Samples with insertions, two raw and two empty, over both segments.
    let mut picked: Vec<Sample> = Vec::new();
    let (mut raw, mut empty) = (0, 0);
    'search: for epoch in 0..8u64 {
        for index in 0..r.len() as u64 {
            let s = r.sample(SampleKey::new(0, epoch, index)).unwrap();
            if s.stats.placed == 0 || (s.empty && empty >= 3) || (!s.empty && raw >= 3) {
                continue;
            }
            if picked.iter().any(|p| p.segment == s.segment && p.frame == s.frame) && raw + empty < 4 {
                continue;
            }
            if s.empty {
                empty += 1
            } else {
                raw += 1
            }
            picked.push(s);
            if raw >= 3 && empty >= 3 {
                break 'search;
            }
        }
    }
    assert!(raw >= 1 && empty >= 2, "{raw} raw and {empty} empty samples with insertions");
    let mut figures: Vec<PairFigure> = Vec::new();
    let mut alone_ious: Vec<f64> = Vec::new();
    let mut inter_psnr: Vec<f64> = Vec::new();
    for s in &picked {
        let world = world_of(&s.segment);
        let (t, world_from_vehicle) = pose(&world, s.frame);
        let inserted: Vec<usize> = (0..s.objects.len()).filter(|k| s.objects[*k].inserted).collect();
        let removed = if s.empty { world.objects_at(t) } else { Vec::new() };
        let mut objects = if s.empty { Vec::new() } else { world.objects_at(t) };
        let base = 30000u16;
        for &k in &inserted {
            objects.push(moved_truth(s, k, base + k as u16));
        }
        let truths: Vec<_> = cams
            .par_iter()
            .map(|nc| truth_render(&world.statics, &objects, world.seed, nc, &world_from_vehicle))
            .collect();
        for (ci, (name, cam)) in cams.iter().enumerate() {
            let truth = &truths[ci];
            let ours = &s.cameras[ci];
            let w = cam.width_px as usize;
            for &k in &inserted {
                let o = &s.objects[k];
                let id = (k + 1) as u16;
                let om: Vec<bool> = ours.ids.iter().map(|v| *v == id).collect();
                let tm: Vec<bool> = truth.ids.iter().map(|v| *v == base + k as u16).collect();
                let (n_o, n_t) = (om.iter().filter(|m| **m).count(), tm.iter().filter(|m| **m).count());
                if n_o.max(n_t) < 50 {
                    continue;
                }
                let px = |img: &[u8], i: usize| [img[i * 3], img[i * 3 + 1], img[i * 3 + 2]];
                let union: Vec<usize> = (0..om.len()).filter(|i| om[*i] || tm[*i]).collect();
                let view = o.per_camera.iter().find(|(n, _)| n == name).map(|(_, v)| v.bbox2d);
                let inside = |i: usize| {
                    view.is_some_and(|b| {
                        let (x, y) = ((i % w) as u32, (i / w) as u32);
                        x >= b[0] && y >= b[1] && x < b[2] && y < b[3]
                    })
                };
                let src_cams = &r.database().objects()[o.db_object.unwrap()].record.cameras;
                // Diagnostics: the model alone against the moved object alone (no scene), and the
                // database mask of the object in its source frame against the truth there.
                let alone = {
                    let model = r.database().model(o.db_object.unwrap()).unwrap();
                    let cfb = cam.camera_from_vehicle() * o.box3.frame_from_box();
                    let img = ringaug_recompose::raster::render_object_lod(
                        &model,
                        cam,
                        &cfb,
                        &Default::default(),
                        1.4,
                    );
                    let (am, _) = mask_of(img.as_ref(), w, cam.height_px as usize);
                    let mt = moved_truth(s, k, 1);
                    let t_alone = truth_render(&[], &[mt], 1, &(*name, *cam), &world_from_vehicle);
                    let tm: Vec<bool> = t_alone.ids.iter().map(|v| *v == 1).collect();
                    iou(&am, &tm).unwrap_or(0.0)
                };
                alone_ious.push(alone);
                let both: Vec<usize> = (0..om.len()).filter(|i| om[*i] && tm[*i]).collect();
                inter_psnr.push(psnr(both.into_iter(), |i| px(&ours.rgb, i), |i| px(&truth.rgb, i)));
                figures.push(PairFigure {
                    class: o.class,
                    range: o.box3.center.coords.truncate().length(),
                    empty: s.empty,
                    on_removed: {
                        let b = moved_truth(s, k, 1).box3;
                        removed.iter().any(|m| m.box3.bev_intersection(&b) > 0.0)
                    },
                    straddles: o.per_camera.len() >= 2,
                    other_camera: !src_cams.iter().any(|c| c == name.as_str()),
                    iou: iou(&om, &tm).unwrap(),
                    psnr: psnr(union.into_iter(), |i| px(&ours.rgb, i), |i| px(&truth.rgb, i)),
                    bbox_share: if n_t == 0 {
                        1.0
                    } else {
                        (0..tm.len()).filter(|i| tm[*i] && inside(*i)).count() as f64 / n_t as f64
                    },
                });
            }
        }
    }
    let pick = |f: &dyn Fn(&PairFigure) -> bool, g: fn(&PairFigure) -> f64| -> Vec<f64> {
        figures.iter().filter(|p| f(p)).map(g).collect()
    };
    let report = |label: &str, f: &dyn Fn(&PairFigure) -> bool| {
        eprintln!(
            "  {label:<28} IoU {}\n  {:<28} union PSNR {}",
            summary(&pick(f, |p| p.iou)),
            "",
            summary(&pick(f, |p| p.psnr))
        );
    };
    eprintln!(
        "end to end: {} samples ({raw} raw, {empty} empty), {} (inserted object, camera) pairs with ≥ 50 true or rendered pixels:",
        picked.len(),
        figures.len()
    );
    report("all pairs", &|_| true);
    report("raw scenes", &|p| !p.empty);
    report("empty scenes", &|p| p.empty);
    report("  where a removed one stood", &|p| p.on_removed);
    report("  elsewhere", &|p| p.empty && !p.on_removed);
    for (c, name) in [
        (ObjectClass::Vehicle, "vehicles"),
        (ObjectClass::Pedestrian, "pedestrians"),
        (ObjectClass::Cyclist, "cyclists"),
    ] {
        report(name, &|p| p.class == c);
    }
    report("range 0-30 m", &|p| p.range < 30.0);
    report("range 30-50 m", &|p| p.range >= 30.0);
    report("straddling two cameras", &|p| p.straddles);
    report("in a camera not its source", &|p| p.other_camera);
    eprintln!("  the model alone vs the moved object alone (no scene) IoU {}", summary(&alone_ious));
    eprintln!("  PSNR over the pixels both call the object's (colour alone) {}", summary(&inter_psnr));
    let shares = pick(&|_| true, |p| p.bbox_share);
    eprintln!("  2D boxes: share of the object's true pixels inside its per-camera box {}", summary(&shares));
    assert!(figures.len() >= 50, "{} pairs", figures.len());
    let (m_iou, m_psnr) = (median(&pick(&|_| true, |p| p.iou)), median(&pick(&|_| true, |p| p.psnr)));
    assert!(m_iou >= 0.90, "median IoU {m_iou}");
    // 22.99 dB measured (2026-12-24); 23.29 with the previous empty scenes, whose depths made
    // the sampler place another set of objects: the PSNR over the pixels both call the object's
    // (the models alone, no scene) moved by the same 0.3 dB (27.71 → 27.43).
    assert!(m_psnr >= 22.9, "median union PSNR {m_psnr}");
    let p10 = quantile(&pick(&|_| true, |p| p.iou), 0.1);
    assert!(p10 >= 0.75, "p10 IoU {p10}");
    // 2D boxes: nearly all of the object's true pixels lie in its box.
    assert!(
        quantile(&shares, 0.1) >= 0.95,
        "p10 share of true pixels inside the 2D box {}",
        quantile(&shares, 0.1)
    );
}

/// True ground height under (x, y) in the vehicle frame of a pose (world ground is z = 0).
fn true_ground_z(
    world_from_vehicle: &ringaug_geometry::Rigid3<ringaug_geometry::World, ringaug_geometry::Vehicle>,
    x: f64,
    y: f64,
) -> f64 {
    let v = world_from_vehicle.inverse();
    let n = v.rotation() * DVec3::Z;
    let p0 = (v * Point3::<ringaug_geometry::World>::origin()).coords;
    (n.dot(p0) - n.x * x - n.y * y) / n.z
}

#[test]
fn placement_holds_over_a_thousand_samples() {
    // Boxes against the nominal vehicle frame's truth (and a thousand re-renders would be slow).
    let r = recomposer(RecomposeConfig { rig: RigConfig::off(), ..RecomposeConfig::default() });
    let frames = r.len();
    let per_frame: usize = 1000usize.div_ceil(frames);
    // Truth per frame: occupancy, ground, movers (vehicle frame).
    let truth: Vec<(
        FreespaceMap,
        ringaug_geometry::Rigid3<ringaug_geometry::World, ringaug_geometry::Vehicle>,
        Vec<Box3>,
    )> = (0..frames)
        .map(|i| {
            let (seg, rec) = r.database().frame_record(i).unwrap();
            let world = world_of(&seg.name);
            let (t, world_from_vehicle) = pose(&world, rec.index);
            let objects = world.objects_at(t);
            let occ = bev_occupancy(&world, &objects, &world_from_vehicle);
            let grid = FreespaceMap::from_states(BEV_CELLS, BEV_CELL_M, occ).unwrap();
            let vfw = world_from_vehicle.inverse();
            let movers = objects.iter().map(|o| o.box3.transformed(&vfw)).collect();
            (grid, world_from_vehicle, movers)
        })
        .collect();
    let keys: Vec<SampleKey> = (0..per_frame as u64)
        .flat_map(|e| (0..frames as u64).map(move |i| SampleKey::new(7, e, i)))
        .collect();
    let d_r = r.config().d_r;
    let results: Vec<(usize, usize, Vec<String>, BTreeMap<String, usize>, Vec<f64>)> = keys
        .par_iter()
        .map(|key| {
            let s = r.sample(*key).unwrap();
            let (grid, world_from_vehicle, movers) = &truth[key.index as usize];
            let mut failures = Vec::new();
            let mut ground_err = Vec::new();
            let mut inserted = 0;
            for (k, o) in s.objects.iter().enumerate().filter(|(_, o)| o.inserted) {
                inserted += 1;
                let b = &o.box3;
                let cells = footprint_cells(grid, b);
                if let Some(c) = cells.iter().find(|&&(rr, cc)| grid.states()[rr * BEV_CELLS + cc] == 1) {
                    failures.push(format!("{key:?} object {k}: on a true obstacle cell {c:?}"));
                }
                for (j, other) in s.objects.iter().enumerate() {
                    if j != k && b.bev_intersection(&other.box3) > 1e-9 {
                        failures.push(format!("{key:?} object {k} overlaps object {j}"));
                    }
                }
                if !s.empty && movers.iter().any(|m| b.bev_intersection(m) > 1e-9) {
                    failures.push(format!("{key:?} object {k} overlaps a true object of the raw scene"));
                }
                let bottom = b.center.z() - b.height / 2.0;
                let g = true_ground_z(world_from_vehicle, b.center.x(), b.center.y());
                ground_err.push((bottom - g).abs());
                let src = &r.database().objects()[o.db_object.unwrap()];
                let (rt, rs) = (b.center.coords.truncate().length(), src.range_m);
                if rt <= rs * (1.0 - d_r) {
                    failures.push(format!("{key:?} object {k}: distance rule {rt} vs source {rs}"));
                }
                let turn = normalize_angle(
                    (b.center.y().atan2(b.center.x()) - src.bearing) - (b.heading - src.box3.heading),
                );
                if turn.abs() > 1e-6 {
                    failures.push(format!("{key:?} object {k}: view rule off by {turn} rad"));
                }
                // 2D boxes enclose every rendered pixel.
                for cam in &s.cameras {
                    let w = cam.cam.width_px as usize;
                    let b2 = o.per_camera.iter().find(|(n, _)| *n == cam.name).map(|(_, v)| v.bbox2d);
                    let (mut n, mut inside) = (0usize, 0usize);
                    for (i, id) in cam.ids.iter().enumerate() {
                        if usize::from(*id) == k + 1 {
                            n += 1;
                            let (x, y) = ((i % w) as u32, (i / w) as u32);
                            inside += usize::from(
                                b2.is_some_and(|b| x >= b[0] && y >= b[1] && x < b[2] && y < b[3]),
                            );
                        }
                    }
                    if n > 0 && (inside as f64) < 0.99 * n as f64 {
                        failures.push(format!(
                            "{key:?} object {k} camera {}: 2D box holds {inside} of {n} pixels",
                            cam.name
                        ));
                    }
                }
            }
            (1, inserted, failures, s.stats.rejected.clone(), ground_err)
        })
        .collect();
    let samples: usize = results.iter().map(|r| r.0).sum();
    let inserted: usize = results.iter().map(|r| r.1).sum();
    let failures: Vec<&String> = results.iter().flat_map(|r| &r.2).collect();
    let mut rejected: BTreeMap<String, usize> = BTreeMap::new();
    for r in &results {
        for (k, v) in &r.3 {
            *rejected.entry(k.clone()).or_default() += v;
        }
    }
    let ground: Vec<f64> = results.iter().flat_map(|r| r.4.iter().copied()).collect();
    let worst_ground = ground.iter().copied().fold(0.0f64, f64::max);
    eprintln!(
        "placement: {samples} samples, {inserted} insertions ({:.1} per sample); rejected {rejected:?}; |box bottom − true ground| median {:.3} m, p90 {:.3} m, worst {worst_ground:.3} m; {} rule failures",
        inserted as f64 / samples as f64,
        median(&ground),
        quantile(&ground, 0.9),
        failures.len()
    );
    for f in failures.iter().take(10) {
        eprintln!("  {f}");
    }
    assert!(samples >= 1000);
    assert!(inserted > samples * 5, "{inserted} insertions over {samples} samples");
    assert!(failures.is_empty(), "{} failures", failures.len());
    assert!(worst_ground <= 0.05, "worst ground error {worst_ground}");
}

#[test]
fn samples_are_a_function_of_the_key() {
    let r = recomposer(RecomposeConfig::default());
    let keys: Vec<SampleKey> = (0..3u64).map(|i| SampleKey::new(5, 1, i)).collect();
    let on = |threads: usize| -> Vec<Sample> {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| keys.par_iter().map(|k| r.sample(*k).unwrap()).collect())
    };
    let (one, two) = (on(1), on(2));
    assert!(
        one.iter().any(|s| !s.motion.is_identity()),
        "no key moved the rig: the re-render is untested here"
    );
    assert!(one == two, "samples differ between 1 and 2 threads");
    // Visible fractions stay fractions after rig motion, and a camera that shows an object says so.
    for s in &one {
        for o in &s.objects {
            assert!((0.0..=1.0).contains(&o.visible), "visible {}", o.visible);
            for (name, v) in &o.per_camera {
                assert!(v.pixels > 0 && v.visible > 0.0 && v.visible <= 1.0, "{name:?}: {v:?}");
            }
        }
    }
    // A fresh database handle gives the same bytes.
    let again = recomposer(RecomposeConfig::default()).sample(keys[0]).unwrap();
    assert!(again == one[0]);
    // Another epoch, another sample of the same scene.
    let other = r.sample(SampleKey::new(5, 2, 0)).unwrap();
    assert_eq!(other.frame, one[0].frame);
    assert!(other.objects != one[0].objects, "epochs 1 and 2 gave the same objects");
    // The mix is exact within each block of 16 consecutive indices.
    let empties = (0..16u64).filter(|i| r.is_empty_scene(&SampleKey::new(5, 1, *i))).count();
    assert_eq!(empties, 8);
}

#[test]
fn bad_databases_and_keys_give_clear_errors() {
    let src = database();
    let dir = tempfile::tempdir().unwrap();
    // Not a database.
    let e = Database::open(dir.path()).err().unwrap();
    assert!(matches!(e, RecomposeError::NotADatabase { .. }) && e.to_string().contains("no db.json"), "{e}");
    // An older format.
    let old = dir.path().join("old");
    copy_db(&src, &old);
    let manifest =
        std::fs::read_to_string(old.join("db.json")).unwrap().replace("\"version\": 2", "\"version\": 1");
    std::fs::write(old.join("db.json"), manifest).unwrap();
    let e = Database::open(&old).err().unwrap().to_string();
    assert!(e.contains("format version 1") && e.contains("db.json"), "{e}");
    // A missing pack.
    let missing = dir.path().join("missing");
    copy_db(&src, &missing);
    let pack = std::fs::read_dir(missing.join("objects"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "pack"))
        .unwrap();
    std::fs::remove_file(&pack).unwrap();
    let e = Database::open(&missing).err().unwrap().to_string();
    assert!(e.contains(&pack.display().to_string()) && e.contains("missing"), "{e}");
    // A flipped byte in a scene image: the sample of that frame names the pack and the offset.
    let flipped = dir.path().join("flipped");
    copy_db(&src, &flipped);
    let db = Database::open(&flipped).unwrap();
    let (seg, rec) = db.frame_record(0).unwrap();
    let blob = rec.cameras[0].rgb.clone();
    let pack = flipped.join("scenes").join(format!("{}.pack", seg.name));
    let mut bytes = std::fs::read(&pack).unwrap();
    bytes[blob.offset as usize + 50] ^= 0x5a;
    std::fs::write(&pack, bytes).unwrap();
    let r = Recomposer::new(db, RecomposeConfig::default()).unwrap();
    let e = (0..16u64).find_map(|e| r.sample(SampleKey::new(0, e, 0)).err()).unwrap().to_string();
    assert!(e.contains("CRC32C") && e.contains(&pack.display().to_string()), "{e}");
    // An index out of range.
    let e = r.sample(SampleKey::new(0, 0, 999)).err().unwrap().to_string();
    assert!(e.contains("999") && e.contains("out of range"), "{e}");
    // An empty object database.
    let none = dir.path().join("none");
    copy_db(&src, &none);
    for p in std::fs::read_dir(none.join("objects")).unwrap().map(|e| e.unwrap().path()) {
        if p.extension().is_some_and(|x| x == "json") {
            let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
            v["objects"] = serde_json::json!([]);
            std::fs::write(&p, serde_json::to_vec(&v).unwrap()).unwrap();
        }
    }
    let e = Database::open(&none).err().unwrap().to_string();
    assert!(e.contains("object database is empty"), "{e}");
    // No valid freespace within the sampling range: no insertion, and the statistics say why.
    let cfg = RecomposeConfig { min_range_m: 190.0, max_range_m: 200.0, ..RecomposeConfig::default() };
    let s = recomposer(cfg).sample(SampleKey::new(0, 0, 1)).unwrap();
    assert_eq!(s.stats.placed, 0);
    assert!(s.stats.wanted == 0 || s.stats.rejected.contains_key("no_freespace"), "{:?}", s.stats);
    // A bad setting names its key.
    let bad = RecomposeConfig { d_r: 1.5, ..RecomposeConfig::default() };
    let e = Recomposer::new(Database::open(&src).unwrap(), bad).err().unwrap().to_string();
    assert!(e.contains("recompose.d_r"), "{e}");
}

/// A database built before 2026-12-22 stores an empty scene as the rectangle of changed pixels
/// over the raw scene; such a patch is still pasted at its place.
#[test]
fn an_older_databases_empty_patch_is_pasted_over_the_raw_scene() {
    use ringaug_decode::encode::{PngLevel, depth_png, jpeg_rgb};
    let src = database();
    let dir = tempfile::tempdir().unwrap();
    let old = dir.path().join("patched");
    copy_db(&src, &old);
    let db = Database::open(&old).unwrap();
    // The first camera with an empty scene, whole as this release writes it.
    let (frame, cam) = (0..db.frames().len())
        .find_map(|f| {
            db.frame_record(f).unwrap().1.cameras.iter().position(|c| c.empty.is_some()).map(|c| (f, c))
        })
        .unwrap();
    let (whole, raw) = (db.load_scene(frame, true).unwrap(), db.load_scene(frame, false).unwrap());
    let (seg, rec) = db.frame_record(frame).unwrap();
    let (seg, frame_index) = (seg.name.clone(), rec.index);
    let (w, h) = (rec.cameras[cam].width as usize, rec.cameras[cam].height as usize);
    // A rectangle of it (not aligned to JPEG blocks), appended to the pack as an older build did.
    let (x0, y0, pw, ph) = (w / 4 + 3, h / 3 + 5, w / 2, h / 3);
    let e = &whole.cameras[cam];
    let rows = |r: usize| (y0 + r) * w + x0;
    let rgb: Vec<u8> = (0..ph).flat_map(|r| e.rgb[rows(r) * 3..(rows(r) + pw) * 3].to_vec()).collect();
    let depth: Vec<f32> = (0..ph).flat_map(|r| e.depth[rows(r)..rows(r) + pw].to_vec()).collect();
    let pack = old.join("scenes").join(format!("{seg}.pack"));
    let bytes = std::fs::read(&pack).unwrap();
    let mut writer = ringaug_db::PackWriter::create(&pack).unwrap();
    // The old pack first, so that its blobs keep their offsets.
    writer.put(&bytes, "application/octet-stream").unwrap();
    let rgb_blob = writer.put(&jpeg_rgb(pw as u32, ph as u32, &rgb, 100).unwrap(), "image/jpeg").unwrap();
    let depth_png = depth_png(pw as u32, ph as u32, &depth, PngLevel::FastDecode).unwrap();
    let depth_blob = writer.put(&depth_png, "image/png").unwrap();
    writer.finish().unwrap();
    let index = old.join("scenes").join(format!("{seg}.json"));
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&index).unwrap()).unwrap();
    let fr = v["frames"].as_array_mut().unwrap().iter_mut().find(|f| f["index"] == frame_index).unwrap();
    fr["cameras"][cam]["empty"] = serde_json::json!({
        "x": x0, "y": y0, "width": pw, "height": ph,
        "rgb": rgb_blob, "depth": depth_blob, "source": null,
    });
    std::fs::write(&index, serde_json::to_vec(&v).unwrap()).unwrap();
    let patched = Database::open(&old).unwrap().load_scene(frame, true).unwrap();
    let (p, r) = (&patched.cameras[cam], &raw.cameras[cam]);
    let mut diff = 0u64;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if (x0..x0 + pw).contains(&x) && (y0..y0 + ph).contains(&y) {
                // Inside: the empty scene's depth to the bit (the PNG is lossless), its colours
                // through a second JPEG.
                assert_eq!(p.depth[i].to_bits(), e.depth[i].to_bits(), "({x}, {y})");
                diff += (0..3).map(|k| u64::from(p.rgb[i * 3 + k].abs_diff(e.rgb[i * 3 + k]))).sum::<u64>();
            } else {
                // Outside: the raw scene, to the byte.
                assert_eq!(p.depth[i].to_bits(), r.depth[i].to_bits(), "({x}, {y})");
                assert_eq!(p.rgb[i * 3..i * 3 + 3], r.rgb[i * 3..i * 3 + 3], "({x}, {y})");
            }
        }
    }
    let mean = diff as f64 / (3 * pw * ph) as f64;
    assert!(mean < 1.5, "mean colour difference {mean} inside the patch");
    // The other cameras keep their whole empty scenes.
    for (k, (a, b)) in patched.cameras.iter().zip(&whole.cameras).enumerate().filter(|(k, _)| *k != cam) {
        assert!(a.rgb == b.rgb && a.depth == b.depth, "camera {k}");
    }
}
