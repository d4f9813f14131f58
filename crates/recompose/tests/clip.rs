//! Clips for temporal detectors, against the synthetic world: inserted objects hold their place
//! (or their path) in the world over every frame of a clip, with stable track ids and the path's
//! velocities; each frame's insertions match the true render of the moved objects seen from that
//! frame; placement stays valid in every frame over two hundred clips; one rig for the clip.
#![allow(clippy::unwrap_used, clippy::type_complexity, missing_docs)]

mod common;

use common::fixture::{long_database, pose, world_of};
use common::*;
use rayon::prelude::*;
use ringaug_freespace::FreespaceMap;
use ringaug_geometry::{Box3, Vehicle};
use ringaug_recompose::place::footprint_cells;
use ringaug_recompose::{
    Clip, ClipConfig, ClipKey, Database, RecomposeConfig, RecomposeError, Recomposer, RigConfig, Sample,
    SampleKey,
};
use ringaug_synth::{BEV_CELL_M, BEV_CELLS, PlacedObject, bev_occupancy};
use std::collections::BTreeMap;

fn recomposer(cfg: RecomposeConfig) -> Recomposer {
    Recomposer::new(Database::open(&long_database()).unwrap(), cfg).unwrap()
}

fn clip_cfg(len: usize, rig: RigConfig) -> RecomposeConfig {
    RecomposeConfig { rig, clip: ClipConfig { len, ..ClipConfig::default() }, ..RecomposeConfig::default() }
}

/// Largest distance between corresponding corners of two boxes (m).
fn corner_gap<F: ringaug_geometry::Frame>(a: &Box3<F>, b: &Box3<F>) -> f64 {
    a.corners().iter().zip(b.corners()).map(|(p, q)| (p.coords - q.coords).length()).fold(0.0, f64::max)
}

/// Over every inserted track of `clips` and every frame: (static gaps, moving gaps, velocity
/// errors, tracks, moving tracks). A gap is the largest corner distance between the frame's label
/// and where the track's world path puts it at the frame's timestamp: at the nominal rig compared
/// in the global frame (the label taken there by the frame's pose); with a rig motion in the moved
/// rig's frame (the path's box taken into the frame by its pose, then into the moved rig). The
/// velocity label is compared with the path's displacement to the next frame (the previous, for
/// the last) over the timestamps' difference, taken into the frame.
fn consistency(clips: &[Clip]) -> (Vec<f64>, Vec<f64>, Vec<f64>, usize, usize) {
    let (mut gaps_static, mut gaps_moving, mut vel_err) = (Vec::new(), Vec::new(), Vec::new());
    let (mut tracks, mut moving) = (0, 0);
    for clip in clips {
        let c = clip.key.clip;
        // One rig motion and one raw/empty choice for every frame.
        for f in &clip.frames {
            assert_eq!(f.sample.motion, clip.motion);
            assert_eq!(f.sample.empty, clip.empty);
            assert_eq!(f.sample.segment, clip.segment);
        }
        let moved_from_vehicle = clip.motion.vehicle_from_moved().inverse();
        let expected = |f: usize, t: &ringaug_recompose::ClipTrack| -> Box3<ringaug_geometry::MovedVehicle> {
            let frame = &clip.frames[f];
            let nominal: Box3<Vehicle> =
                t.box_at(frame.timestamp_micros).transformed(&frame.global_from_vehicle.inverse());
            clip.motion.move_box(&nominal)
        };
        for t in &clip.tracks {
            tracks += 1;
            moving += usize::from(t.moving());
            for (k, f) in clip.frames.iter().enumerate() {
                // Exactly one label of this track in every frame, inserted.
                let mine: Vec<_> = f
                    .sample
                    .objects
                    .iter()
                    .filter(|o| o.track.as_deref() == Some(t.track.as_str()))
                    .collect();
                assert_eq!(mine.len(), 1, "clip {c} frame {k}: track {}", t.track);
                let o = mine[0];
                assert!(o.inserted && o.db_object == Some(t.db_object));
                let label = o.box3.cast_frame::<ringaug_geometry::MovedVehicle>();
                let gap = if clip.motion.is_identity() {
                    corner_gap(&o.box3.transformed(&f.global_from_vehicle), &t.box_at(f.timestamp_micros))
                } else {
                    corner_gap(&label, &expected(k, t))
                };
                if t.moving() {
                    gaps_moving.push(gap)
                } else {
                    gaps_static.push(gap)
                }
                let j = if k + 1 < clip.frames.len() { k + 1 } else { k - 1 };
                let other = &clip.frames[j];
                let dt = (other.timestamp_micros - f.timestamp_micros) as f64 * 1e-6;
                let v_global = (t.box_at(other.timestamp_micros).center.coords
                    - t.box_at(f.timestamp_micros).center.coords)
                    / dt;
                let v =
                    moved_from_vehicle.rotation() * (f.global_from_vehicle.inverse().rotation() * v_global);
                let [vx, vy] = o.velocity.unwrap();
                vel_err.push((vx - v.x).hypot(vy - v.y));
            }
        }
        // Original objects keep their label ids as tracks.
        for f in &clip.frames {
            for o in f.sample.objects.iter().filter(|o| !o.inserted) {
                assert!(o.track.as_deref().is_some_and(|t| !t.starts_with("ringaug-")));
            }
        }
    }
    (gaps_static, gaps_moving, vel_err, tracks, moving)
}

#[test]
fn inserted_objects_hold_their_world_place_and_path_over_a_clip() {
    let worst = |v: &[f64]| v.iter().copied().fold(0.0f64, f64::max);
    for (label, rig) in [("nominal rig", RigConfig::off()), ("rig perturbation", RigConfig::default())] {
        let r = recomposer(clip_cfg(6, rig));
        let n = r.clip_frames().len() as u64;
        assert_eq!(n, 6, "two 20-frame segments give 3 clips of 6 each");
        let epochs = if label == "nominal rig" { 4 } else { 1 };
        let clips: Vec<Clip> = (0..epochs)
            .flat_map(|e| (0..n).map(move |c| ClipKey::new(3, e, c)))
            .map(|k| r.clip(k).unwrap())
            .collect();
        assert!(clips.iter().all(|c| c.frames.len() == 6));
        let moved = clips.iter().filter(|c| !c.motion.is_identity()).count();
        let (gs, gm, ve, tracks, moving) = consistency(&clips);
        eprintln!(
            "clips, {label}: {} clips ({moved} with a rig motion), {} frames, {tracks} inserted tracks ({moving} moving); corner gap over every (track, frame): static worst {:.2e} m (n {}), moving worst {:.2e} m (n {}); velocity label error worst {:.2e} m/s (n {})",
            clips.len(),
            clips.len() * 6,
            worst(&gs),
            gs.len(),
            worst(&gm),
            gm.len(),
            worst(&ve),
            ve.len()
        );
        assert!(tracks >= 12 && moving >= 4 && tracks - moving >= 4, "{tracks} tracks, {moving} moving");
        assert!(worst(&gs) <= 1e-3, "static worst {}", worst(&gs));
        assert!(worst(&gm) <= 1e-3, "moving worst {}", worst(&gm));
        assert!(worst(&ve) <= 0.01, "velocity worst {}", worst(&ve));
        if label != "nominal rig" {
            assert!(moved >= 1, "no clip with a rig motion");
            continue;
        }
        // The originals' velocity labels against the synthetic world's true velocities, taken into
        // each frame's vehicle frame.
        let (mut err, mut unknown, mut originals) = (Vec::new(), 0, 0);
        for clip in clips.iter().filter(|c| !c.empty) {
            let world = world_of(&clip.segment);
            for f in &clip.frames {
                let (t, world_from_vehicle) = pose(&world, f.sample.frame);
                let truth = world.objects_at(t);
                for o in f.sample.objects.iter().filter(|o| !o.inserted) {
                    originals += 1;
                    let m = truth.iter().find(|m| Some(m.id.as_str()) == o.track.as_deref()).unwrap();
                    let v = world_from_vehicle.inverse().rotation() * m.velocity;
                    match o.velocity {
                        Some([x, y]) => err.push((x - v.x).hypot(y - v.y)),
                        None => unknown += 1,
                    }
                }
            }
        }
        eprintln!(
            "  originals' velocity labels against the truth: {originals} (object, frame) labels, {unknown} without a velocity; error median {:.2e} · p90 {:.2e} · max {:.2e} m/s",
            median(&err),
            quantile(&err, 0.9),
            err.iter().copied().fold(0.0f64, f64::max)
        );
        assert!(originals >= 50 && unknown * 20 <= originals, "{originals} originals, {unknown} unknown");
        assert!(quantile(&err, 0.9) <= 0.05, "p90 velocity error {}", quantile(&err, 0.9));
    }
}

/// The true object behind inserted object `k` of `s` (a sample, or a clip's frame), placed where
/// it was put, in the target world, with instance id `instance`.
fn moved_truth(s: &Sample, k: usize, instance: u16) -> PlacedObject {
    let o = &s.objects[k];
    let src = o.source.as_ref().unwrap();
    let src_world = world_of(&src.segment);
    let (t_src, _) = pose(&src_world, src.frame);
    let mover = src_world.objects_at(t_src).into_iter().find(|m| m.id == src.track_id).unwrap();
    let (_, world_from_vehicle) = pose(&world_of(&s.segment), s.frame);
    PlacedObject { instance, box3: box_to_world(&world_from_vehicle, &o.box3), ..mover }
}

/// Mask IoU and union PSNR of each (inserted object, camera) pair of `s` with ≥ 50 true or
/// rendered pixels, against the world rendered with the moved objects from the same pose.
fn truth_pairs(
    s: &Sample,
    cams: &[(ringaug_decode::CameraName, ringaug_geometry::PinholeCamera)],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let world = world_of(&s.segment);
    let (t, world_from_vehicle) = pose(&world, s.frame);
    let inserted: Vec<usize> = (0..s.objects.len()).filter(|k| s.objects[*k].inserted).collect();
    let mut objects = if s.empty { Vec::new() } else { world.objects_at(t) };
    let base = 30000u16;
    for &k in &inserted {
        objects.push(moved_truth(s, k, base + k as u16));
    }
    let truths: Vec<_> = cams
        .par_iter()
        .map(|nc| truth_render(&world.statics, &objects, world.seed, nc, &world_from_vehicle))
        .collect();
    let (mut ious, mut psnrs, mut visible) = (Vec::new(), Vec::new(), Vec::new());
    for (cam_i, truth) in truths.iter().enumerate() {
        let ours = &s.cameras[cam_i];
        for &k in &inserted {
            let om: Vec<bool> = ours.ids.iter().map(|v| usize::from(*v) == k + 1).collect();
            let tm: Vec<bool> = truth.ids.iter().map(|v| *v == base + k as u16).collect();
            let (n_o, n_t) = (om.iter().filter(|m| **m).count(), tm.iter().filter(|m| **m).count());
            if n_o.max(n_t) < 50 {
                continue;
            }
            let px = |img: &[u8], i: usize| [img[i * 3], img[i * 3 + 1], img[i * 3 + 2]];
            let union = (0..om.len()).filter(|i| om[*i] || tm[*i]);
            ious.push(iou(&om, &tm).unwrap());
            psnrs.push(psnr(union, |i| px(&ours.rgb, i), |i| px(&truth.rgb, i)));
            let name = cams[cam_i].0;
            visible.push(
                s.objects[k].per_camera.iter().find(|(n, _)| *n == name).map_or(0.0, |(_, v)| v.visible),
            );
        }
    }
    (ious, psnrs, visible)
}

/// Largest minus smallest of the per-item medians of items with ≥ 5 values.
fn spread(per_item: &[&Vec<f64>]) -> f64 {
    let m: Vec<f64> = per_item.iter().filter(|v| v.len() >= 5).map(|v| median(v)).collect();
    m.iter().copied().fold(f64::MIN, f64::max) - m.iter().copied().fold(f64::MAX, f64::min)
}

#[test]
fn every_frame_of_a_clip_matches_the_true_render() {
    // Against the truth at the nominal rig.
    let r = recomposer(clip_cfg(4, RigConfig::off()));
    let cams = working_cameras();
    // The first clips with at least two insertions, eight raw and eight empty where there are.
    let mut picked: Vec<Clip> = Vec::new();
    'search: for e in 0..8 {
        for c in 0..r.clip_frames().len() as u64 {
            let clip = r.clip(ClipKey::new(0, e, c)).unwrap();
            if clip.tracks.len() >= 2 && picked.iter().filter(|p| p.empty == clip.empty).count() < 8 {
                picked.push(clip);
            }
            if picked.len() == 16 {
                break 'search;
            }
        }
    }
    assert!(picked.len() >= 2, "{} clips with insertions", picked.len());
    // Per (clip, frame): the figures of its pairs; beside them, independent samples of the same
    // frames (the single-frame path, same settings).
    let mut clip_frames: Vec<(usize, usize, Vec<f64>, Vec<f64>)> = Vec::new();
    let mut singles: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = Vec::new();
    let mut clip_visible: Vec<f64> = Vec::new();
    for (ci, clip) in picked.iter().enumerate() {
        for (f, frame) in clip.frames.iter().enumerate() {
            let (i, p, v) = truth_pairs(&frame.sample, &cams);
            clip_visible.extend(v);
            clip_frames.push((ci, f, i, p));
            singles.push(truth_pairs(
                &r.sample(SampleKey::new(0, clip.key.epoch, frame.index as u64)).unwrap(),
                &cams,
            ));
        }
    }
    let flat = |v: Vec<&Vec<f64>>| -> Vec<f64> { v.into_iter().flatten().copied().collect() };
    let all_iou = flat(clip_frames.iter().map(|p| &p.2).collect());
    let all_psnr = flat(clip_frames.iter().map(|p| &p.3).collect());
    let one_iou = flat(singles.iter().map(|p| &p.0).collect());
    let one_psnr = flat(singles.iter().map(|p| &p.1).collect());
    eprintln!(
        "clip frames against the truth: {} clips ({} empty), {} frames, {} (inserted object, camera) pairs with ≥ 50 true or rendered pixels",
        picked.len(),
        picked.iter().filter(|c| c.empty).count(),
        clip_frames.len(),
        all_iou.len()
    );
    eprintln!(
        "  clips, all pairs: IoU {}
  {:<18} union PSNR {}",
        summary(&all_iou),
        "",
        summary(&all_psnr)
    );
    eprintln!(
        "  independent samples of the same frames: IoU {}
  {:<18} union PSNR {}",
        summary(&one_iou),
        "",
        summary(&one_psnr)
    );
    // Beside the whole, the pairs whose label is at least 80% visible in that camera: an object
    // is judged once per clip, so in some frames it stands more hidden than τ_o lets a sample's.
    let one_visible: Vec<f64> = singles.iter().flat_map(|p| p.2.iter().copied()).collect();
    let seen = |ious: &[f64], vis: &[f64]| -> Vec<f64> {
        ious.iter().zip(vis).filter(|(_, v)| **v >= 0.8).map(|(i, _)| *i).collect()
    };
    eprintln!(
        "  pairs ≥ 80% visible: clips IoU {} · independent samples IoU {}",
        summary(&seen(&all_iou, &clip_visible)),
        summary(&seen(&one_iou, &one_visible))
    );
    for (ci, f, ious, psnrs) in &clip_frames {
        eprintln!("  clip {ci} frame {f}: IoU {} · PSNR {}", summary(ious), summary(psnrs));
    }
    // Within each clip, how far its frames' medians lie apart, against the same among the
    // independent samples.
    let clip_spread = |g: fn(&(usize, usize, Vec<f64>, Vec<f64>)) -> &Vec<f64>| {
        (0..picked.len())
            .map(|ci| spread(&clip_frames.iter().filter(|p| p.0 == ci).map(g).collect::<Vec<_>>()))
            .filter(|s| s.is_finite() && *s >= 0.0)
            .fold(0.0f64, f64::max)
    };
    let (iou_spread, psnr_spread) = (clip_spread(|p| &p.2), clip_spread(|p| &p.3));
    let one_iou_spread = spread(&singles.iter().map(|p| &p.0).collect::<Vec<_>>());
    let one_psnr_spread = spread(&singles.iter().map(|p| &p.1).collect::<Vec<_>>());
    eprintln!(
        "  spread of per-frame medians (frames with ≥ 5 pairs): within a clip, worst IoU {iou_spread:.3} · PSNR {psnr_spread:.2} dB; across the independent samples IoU {one_iou_spread:.3} · PSNR {one_psnr_spread:.2} dB"
    );
    assert!(all_iou.len() >= 400, "{} pairs", all_iou.len());
    // Measured (2026-12-24, 16 clips, 685 pairs): median IoU 0.911 against 0.917 for independent
    // samples of the same frames, union PSNR 23.05 dB against 22.63. (With 6 clips the medians
    // were 0.893 and 0.915: a clip's pairs are its objects L times over, so it takes more clips
    // to measure as closely.)
    assert!(median(&all_iou) >= 0.90, "median IoU {}", median(&all_iou));
    assert!(
        median(&all_iou) >= median(&one_iou) - 0.03,
        "median IoU {} against {}",
        median(&all_iou),
        median(&one_iou)
    );
    assert!(quantile(&all_iou, 0.1) >= quantile(&one_iou, 0.1) - 0.03, "p10 IoU");
    assert!(median(&all_psnr) >= 22.9, "median union PSNR {}", median(&all_psnr));
    assert!(
        median(&all_psnr) >= median(&one_psnr) - 0.3,
        "median union PSNR {} against {} for independent samples",
        median(&all_psnr),
        median(&one_psnr)
    );
    // Within a clip the frames' figures vary no more than independent samples' do.
    assert!(iou_spread <= one_iou_spread, "IoU spread {iou_spread} against {one_iou_spread}");
    assert!(psnr_spread <= one_psnr_spread, "PSNR spread {psnr_spread} against {one_psnr_spread}");
}

#[test]
fn placement_holds_in_every_frame_over_two_hundred_clips() {
    // Truth per database frame: occupancy and the true movers (vehicle frame).
    let db = Database::open(&long_database()).unwrap();
    let truth: Vec<(FreespaceMap, Vec<Box3>)> = (0..db.frames().len())
        .into_par_iter()
        .map(|i| {
            let (seg, rec) = db.frame_record(i).unwrap();
            let world = world_of(&seg.name);
            let (t, world_from_vehicle) = pose(&world, rec.index);
            let objects = world.objects_at(t);
            let occ = bev_occupancy(&world, &objects, &world_from_vehicle);
            let grid = FreespaceMap::from_states(BEV_CELLS, BEV_CELL_M, occ).unwrap();
            let vfw = world_from_vehicle.inverse();
            (grid, objects.iter().map(|o| o.box3.transformed(&vfw)).collect())
        })
        .collect();
    // L = 4 (10 clips an epoch) and L = 8 (4 clips an epoch).
    let mut keys: Vec<(usize, ClipKey)> = Vec::new();
    for (len, epochs) in [(4usize, 16u64), (8, 10)] {
        let n = recomposer(clip_cfg(len, RigConfig::off())).clip_frames().len() as u64;
        keys.extend((0..epochs).flat_map(|e| (0..n).map(move |c| (len, ClipKey::new(5, e, c)))));
    }
    let by_len: BTreeMap<usize, Recomposer> =
        [4usize, 8].into_iter().map(|l| (l, recomposer(clip_cfg(l, RigConfig::off())))).collect();
    let results: Vec<(usize, usize, usize, Vec<String>, BTreeMap<String, usize>, usize, (usize, usize))> =
        keys.par_iter()
            .map(|(len, key)| {
                let clip = by_len[len].clip(*key).unwrap();
                let mut failures = Vec::new();
                for (f, frame) in clip.frames.iter().enumerate() {
                    let (grid, movers) = &truth[frame.index];
                    let s = &frame.sample;
                    for (k, o) in s.objects.iter().enumerate().filter(|(_, o)| o.inserted) {
                        let b = &o.box3;
                        if let Some(c) = footprint_cells(grid, b)
                            .iter()
                            .find(|&&(rr, cc)| grid.states()[rr * BEV_CELLS + cc] == 1)
                        {
                            failures
                                .push(format!("{key:?} frame {f} object {k}: on a true obstacle cell {c:?}"));
                        }
                        for (j, other) in s.objects.iter().enumerate() {
                            if j != k && b.bev_intersection(&other.box3) > 1e-9 {
                                failures.push(format!("{key:?} frame {f} object {k} overlaps object {j}"));
                            }
                        }
                        if !s.empty && movers.iter().any(|m| b.bev_intersection(m) > 1e-9) {
                            failures.push(format!("{key:?} frame {f} object {k} overlaps a true object"));
                        }
                    }
                }
                let st = &clip.stats;
                // Beside it, an independent sample of the clip's reference frame.
                let reference = &clip.frames[(clip.frames.len() - 1) / 2];
                let one =
                    by_len[len].sample(SampleKey::new(key.seed, key.epoch, reference.index as u64)).unwrap();
                let single = (one.stats.wanted, one.stats.placed);
                (clip.frames.len(), st.tried, st.placed, failures, st.rejected.clone(), st.wanted, single)
            })
            .collect();
    let clips = results.len();
    let frames: usize = results.iter().map(|r| r.0).sum();
    let tried: usize = results.iter().map(|r| r.1).sum();
    let placed: Vec<f64> = results.iter().map(|r| r.2 as f64).collect();
    let wanted: usize = results.iter().map(|r| r.5).sum();
    let failures: Vec<&String> = results.iter().flat_map(|r| &r.3).collect();
    let mut rejected: BTreeMap<String, usize> = BTreeMap::new();
    for r in &results {
        for (k, v) in &r.4 {
            *rejected.entry(k.clone()).or_default() += v;
        }
    }
    eprintln!(
        "clip placement: {clips} clips ({frames} frames; L = 4 and 8), {wanted} insertions wanted, {tried} positions tried, {} placed (per clip {}); rejected {rejected:?}; {} failures",
        placed.iter().sum::<f64>(),
        summary(&placed),
        failures.len()
    );
    let tried_per_clip: Vec<f64> = results.iter().map(|r| r.1 as f64).collect();
    let share = |w: usize, p: usize| if w == 0 { f64::NAN } else { p as f64 / w as f64 };
    let clip_share: Vec<f64> = results.iter().map(|r| share(r.5, r.2)).filter(|v| v.is_finite()).collect();
    let one_share: Vec<f64> = results.iter().map(|r| share(r.6.0, r.6.1)).filter(|v| v.is_finite()).collect();
    eprintln!(
        "  per clip: tried {}; placed ÷ wanted {} (clips wanting any); an independent sample of each clip's reference frame: placed ÷ wanted {}",
        summary(&tried_per_clip),
        summary(&clip_share),
        summary(&one_share)
    );
    for f in failures.iter().take(10) {
        eprintln!("  {f}");
    }
    for ((len, key), r) in keys.iter().zip(&results).filter(|(_, r)| r.2 == 0).take(8) {
        eprintln!("  nothing placed: L = {len} {key:?}: wanted {}, tried {}, rejected {:?}", r.5, r.1, r.4);
    }
    assert!(clips >= 200, "{clips} clips");
    assert!(failures.is_empty(), "{} failures", failures.len());
    assert!(placed.iter().sum::<f64>() >= 2.0 * clips as f64, "too few insertions");
}

#[test]
fn a_clip_is_a_function_of_its_key_and_bad_keys_are_named() {
    let r = recomposer(clip_cfg(4, RigConfig::default()));
    let a = r.clip(ClipKey::new(9, 1, 2)).unwrap();
    let b = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| r.clip(ClipKey::new(9, 1, 2)).unwrap());
    assert_eq!(a, b);
    assert_ne!(a, r.clip(ClipKey::new(9, 2, 2)).unwrap());
    // A clip's frames are consecutive frames of one segment, in time order.
    let idx: Vec<usize> = a.frames.iter().map(|f| f.sample.frame).collect();
    assert!(idx.windows(2).all(|w| w[1] == w[0] + 1), "{idx:?}");
    let n = r.clip_frames().len() as u64;
    let err = r.clip(ClipKey::new(9, 1, n)).unwrap_err();
    assert!(matches!(err, RecomposeError::ClipOutOfRange { .. }));
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("clip {n} is out of range")) && msg.contains("recompose.clip.len"),
        "{msg}"
    );
    // Settings out of range name their key.
    let bad = RecomposeConfig {
        clip: ClipConfig { len: 0, ..ClipConfig::default() },
        ..RecomposeConfig::default()
    };
    let e = Recomposer::new(Database::open(&long_database()).unwrap(), bad).err().unwrap().to_string();
    assert!(e.contains("recompose.clip.len"), "{e}");
    // A single sample of a clip's frame is unchanged by the clip settings.
    let other = ClipConfig { len: 6, stride: 2, moving_share: 1.0, ..ClipConfig::default() };
    let r6 = recomposer(RecomposeConfig { clip: other, ..RecomposeConfig::default() });
    let s1 = r6.sample(SampleKey::new(9, 1, 3)).unwrap();
    let s2 = recomposer(RecomposeConfig::default()).sample(SampleKey::new(9, 1, 3)).unwrap();
    assert_eq!(s1, s2);
    assert!(s1.objects.iter().all(|o| o.track.is_none() && o.velocity.is_none()));
}
