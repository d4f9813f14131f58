//! Rig perturbation against the synthetic world's truth: the five cameras re-rendered from a
//! moved rig, compared with the world rendered from that rig; the paper's recipe side by side;
//! the seams; the moved labels.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::fixture::{database, long_database, pose, world_of};
use common::*;
use rayon::prelude::*;
use ringaug_decode::CameraName;
use ringaug_decompose::masks::{in_hull, projected_hull};
use ringaug_freespace::GroundPlane;
use ringaug_geometry::{Box3, PinholeCamera, Pixel, Rigid3, Vehicle, World as WorldFrame};
use ringaug_recompose::CameraRgbd;
use ringaug_recompose::rewarp::rewarp_camera_reference;
use ringaug_recompose::{
    Database, Neighbours, RewarpParams, Rewarped, RgbdView, RigConfig, RigMotion, rewarp_ring,
    rewarp_ring_with,
};

/// The scene of the first test: database frame `INDEX` (a raw scene) of the shared fixture and
/// its world (its segment of three frames has no neighbours at the default stride).
const INDEX: usize = 1;
/// The scene of the second: frame `LONG_INDEX` of the long database (mid-segment) ...
const LONG_INDEX: usize = 10;
/// ... and its neighbouring frames with the default settings (one before, one after, a stride
/// of 2), as offsets in the segment.
const LONG_NEIGHBOURS: [isize; 2] = [-2, 2];

struct Truth {
    names: Vec<CameraName>,
    cams: Vec<PinholeCamera>,
    statics: Vec<ringaug_synth::Primitive>,
    objects: Vec<ringaug_synth::PlacedObject>,
    seed: u64,
    world_from_vehicle: Rigid3<WorldFrame, Vehicle>,
    /// The true ground plane in the vehicle frame.
    ground: GroundPlane,
    nominal: Vec<CameraRgbd>,
    /// The neighbouring frames' true static scenes (no movable object): cameras posed in this
    /// frame's vehicle frame, and their renders.
    neighbours: Vec<(PinholeCamera, CameraRgbd)>,
    /// The same static scene seen from this frame's own pose (what a parked ego's other frames
    /// show).
    parked: Vec<(PinholeCamera, CameraRgbd)>,
}

impl Truth {
    fn new(segment: &str, frame: usize, offsets: &[isize]) -> Self {
        let world = world_of(segment);
        let (t, world_from_vehicle) = pose(&world, frame);
        let (names, cams): (Vec<CameraName>, Vec<PinholeCamera>) = working_cameras().into_iter().unzip();
        let objects = world.objects_at(t);
        let nominal = names
            .par_iter()
            .zip(&cams)
            .map(|(n, c)| truth_render_aa(&world.statics, &objects, world.seed, *n, c, &world_from_vehicle))
            .collect();
        // World ground z = 0: in the vehicle frame, row 3 of world_from_vehicle.
        let r = world_from_vehicle.rotation();
        let ground = GroundPlane::from_coefficients(
            r.x_axis.z,
            r.y_axis.z,
            r.z_axis.z,
            world_from_vehicle.translation().z,
        )
        .unwrap();
        let vehicle_from_world = world_from_vehicle.inverse();
        let statics_from = |pose: Rigid3<WorldFrame, Vehicle>| -> Vec<(PinholeCamera, CameraRgbd)> {
            let posed: Vec<PinholeCamera> = cams
                .iter()
                .map(|c| PinholeCamera {
                    vehicle_from_camera: vehicle_from_world
                        .then_from(&pose)
                        .then_from(&c.vehicle_from_camera),
                    ..*c
                })
                .collect();
            posed
                .into_par_iter()
                .zip(names.par_iter())
                .map(|(c, n)| {
                    let r = truth_render_aa(&world.statics, &[], world.seed, *n, &c, &world_from_vehicle);
                    (c, r)
                })
                .collect()
        };
        let neighbours = offsets
            .iter()
            .flat_map(|j| statics_from(pose(&world, frame.checked_add_signed(*j).unwrap()).1))
            .collect();
        let parked = statics_from(world_from_vehicle);
        Self {
            names,
            cams,
            statics: world.statics,
            objects,
            seed: world.seed,
            world_from_vehicle,
            ground,
            nominal,
            neighbours,
            parked,
        }
    }

    fn moved(&self, m: &RigMotion) -> Vec<CameraRgbd> {
        self.cams
            .par_iter()
            .zip(&self.names)
            .map(|(c, n)| {
                truth_render_aa(
                    &self.statics,
                    &self.objects,
                    self.seed,
                    *n,
                    &m.moved_camera(c),
                    &self.world_from_vehicle,
                )
            })
            .collect()
    }

    fn views(&self) -> Vec<RgbdView<'_>> {
        self.cams
            .iter()
            .zip(&self.nominal)
            .map(|(c, r)| RgbdView { cam: c, rgb: &r.rgb, depth: &r.depth, ids: &r.ids })
            .collect()
    }
}

/// The truth through `cam`, anti-aliased as a camera is: colour the mean of 3×3 samples per
/// pixel, depth and instance those of the centre sample (the pixel centre itself).
fn truth_render_aa(
    statics: &[ringaug_synth::Primitive],
    objects: &[ringaug_synth::PlacedObject],
    seed: u64,
    name: CameraName,
    cam: &PinholeCamera,
    pose: &Rigid3<WorldFrame, Vehicle>,
) -> CameraRgbd {
    let (w, h) = (cam.width_px as usize, cam.height_px as usize);
    let fine = cam.resized_cropped(3.0, 0.0, 0.0, cam.width_px * 3, cam.height_px * 3);
    let r = truth_render(statics, objects, seed, &(name, fine), pose);
    let mut out = CameraRgbd::new(name, *cam, vec![0; w * h * 3], vec![0.0; w * h], vec![0; w * h]);
    for i in 0..w * h {
        let (c, row) = (i % w, i / w);
        let centre = (3 * row + 1) * 3 * w + 3 * c + 1;
        out.depth[i] = r.depth[centre];
        out.ids[i] = r.ids[centre];
        for ch in 0..3 {
            let mut sum = 0u32;
            for dy in 0..3 {
                for dx in 0..3 {
                    sum += u32::from(r.rgb[((3 * row + dy) * 3 * w + 3 * c + dx) * 3 + ch]);
                }
            }
            out.rgb[i * 3 + ch] = ((sum + 4) / 9) as u8;
        }
    }
    out
}

/// Who sees a target pixel's true surface point in the nominal rig (depth within 3 %).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Seen {
    /// The target's own camera (the study's "co-visible").
    Own,
    /// Only another camera (content that crosses a seam).
    Neighbour,
    /// No camera of the frame, but a neighbouring frame's static scene.
    OtherFrame,
    /// No camera of the frame nor of its neighbours: truly unobserved.
    Nobody,
}

/// Whether camera `c` (its render `r`) sees the vehicle-frame point `p`: it samples the surface
/// within a pixel of the projection at a depth within 3% (the nearest pixel alone misjudges
/// silhouettes by a sub-pixel offset).
fn sees(c: &PinholeCamera, r: &CameraRgbd, p: ringaug_geometry::Point3<Vehicle>) -> bool {
    let q = c.camera_from_vehicle() * p;
    c.project_camera_point(q).filter(|_| q.z() > 0.1).is_some_and(|s| {
        let (x, y) = (s.u.floor() as i64, s.v.floor() as i64);
        (-1..=1).any(|dy| {
            (-1..=1).any(|dx| {
                let (x, y) = (x + dx, y + dy);
                if !(x >= 0 && y >= 0 && x < i64::from(c.width_px) && y < i64::from(c.height_px)) {
                    return false;
                }
                let z = f64::from(r.depth[y as usize * c.width_px as usize + x as usize]);
                z > 0.0 && (z - q.z()).abs() <= 0.03 * q.z()
            })
        })
    })
}

/// The true surface point of pixel `i` of `target` (its true render `moved`), if not sky.
fn surface_point(
    target: &PinholeCamera,
    moved: &CameraRgbd,
    i: usize,
) -> Option<ringaug_geometry::Point3<Vehicle>> {
    let w = target.width_px as usize;
    let d = f64::from(moved.depth[i]);
    let px = Pixel::new((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
    (d > 0.0).then(|| target.vehicle_from_camera * target.unproject(px, d))
}

/// Per target pixel of camera `own`: who sees its true surface point. Sky pixels (no true depth)
/// are `None`: every figure leaves them out.
fn covisible(truth: &Truth, own: usize, target: &PinholeCamera, moved: &CameraRgbd) -> Vec<Option<Seen>> {
    (0..moved.depth.len())
        .map(|i| {
            let p = surface_point(target, moved, i)?;
            let frame = truth.cams.iter().zip(&truth.nominal);
            Some(if sees(&truth.cams[own], &truth.nominal[own], p) {
                Seen::Own
            } else if frame.clone().any(|(c, r)| sees(c, r, p)) {
                Seen::Neighbour
            } else if truth.neighbours.iter().any(|(c, r)| sees(c, r, p)) {
                Seen::OtherFrame
            } else {
                Seen::Nobody
            })
        })
        .collect()
}

/// Of the pixels of camera `own` that no camera of the frame sees, how many a parked ego's other
/// frames (the static scene from the frame's own pose) see.
fn parked_gain(truth: &Truth, target: &PinholeCamera, moved: &CameraRgbd, covis: &[Option<Seen>]) -> usize {
    (0..covis.len())
        .filter(|i| matches!(covis[*i], Some(Seen::OtherFrame | Seen::Nobody)))
        .filter_map(|i| surface_point(target, moved, i))
        .filter(|p| truth.parked.iter().any(|(c, r)| sees(c, r, *p)))
        .count()
}

fn rgb(img: &[u8], i: usize) -> [u8; 3] {
    [img[i * 3], img[i * 3 + 1], img[i * 3 + 2]]
}

/// Figures of one camera of one motion.
#[derive(Clone, Copy, Debug, Default)]
struct CameraFigure {
    /// Over the pixels the own camera saw.
    psnr_covis: f64,
    /// Over the pixels only a neighbour saw (NaN when none).
    psnr_neighbour: f64,
    neighbour: usize,
    /// Over the pixels some camera saw.
    psnr_seen: f64,
    /// Over those of them within `SEAM_PX` of a border that faces a neighbour camera ...
    psnr_seam: f64,
    /// ... and the rest.
    psnr_interior: f64,
    /// Squared errors and channel counts of the seam band, the interior and the pixels only a
    /// neighbour saw, to pool over cameras.
    pooled: [(f64, usize); 3],
    psnr_all: f64,
    holes: f64,
    /// Of the truly unobserved non-sky pixels, the share the observed mask marks unobserved.
    unobserved_marked: f64,
    unobserved: usize,
    /// Pixels the reference left black (its holes after the fill).
    black: f64,
}

/// Squared error and channel count of `out` against `truth` over `over`.
fn sq_err(over: &[usize], a: &[u8], b: &[u8]) -> (f64, usize) {
    let se = over
        .iter()
        .flat_map(|i| (0..3).map(move |ch| (f64::from(a[i * 3 + ch]) - f64::from(b[i * 3 + ch])).powi(2)))
        .sum();
    (se, over.len() * 3)
}

fn pooled_psnr(parts: impl Iterator<Item = (f64, usize)>) -> f64 {
    let (se, n) = parts.fold((0.0, 0), |(s, n), (a, b)| (s + a, n + b));
    if n == 0 { f64::NAN } else { psnr_of(se, n) }
}

/// Which borders of camera `k` (Waymo order) face a neighbour: (left, right). The side cameras
/// meet the front-side cameras with their forward border only.
fn seam_borders(k: usize) -> (bool, bool) {
    match k {
        3 => (false, true),
        4 => (true, false),
        _ => (true, true),
    }
}

fn figure(
    k: usize,
    out: &Rewarped,
    moved: &CameraRgbd,
    covis: &[Option<Seen>],
    frames: bool,
) -> CameraFigure {
    let n = covis.len();
    let px = |keep: &dyn Fn(Seen) -> bool| -> Vec<usize> {
        (0..n).filter(|i| covis[*i].is_some_and(keep)).collect()
    };
    let covis_px = px(&|s| s == Seen::Own);
    let neighbour_px = px(&|s| s == Seen::Neighbour);
    // With the neighbouring frames as sources, what they see counts as seen.
    let unseen = |s: Seen| s == Seen::Nobody || (!frames && s == Seen::OtherFrame);
    let seen_px = px(&|s| !unseen(s));
    let all_px = px(&|_| true);
    let unobserved = px(&|s| unseen(s));
    let marked = unobserved.iter().filter(|i| !out.observed[**i]).count();
    let w = moved.size().0;
    let (left, right) = seam_borders(k);
    let near_seam = |i: &usize| (left && i % w < SEAM_PX) || (right && i % w >= w - SEAM_PX);
    let (seam_px, interior_px): (Vec<usize>, Vec<usize>) = seen_px.iter().partition(|i| near_seam(i));
    let score = |over: &[usize]| {
        if over.is_empty() {
            f64::NAN
        } else {
            psnr(over.iter().copied(), |i| rgb(&out.rgb, i), |i| rgb(&moved.rgb, i))
        }
    };
    CameraFigure {
        psnr_covis: score(&covis_px),
        psnr_neighbour: score(&neighbour_px),
        neighbour: neighbour_px.len(),
        psnr_seen: score(&seen_px),
        psnr_seam: score(&seam_px),
        psnr_interior: score(&interior_px),
        pooled: [seam_px, interior_px, neighbour_px.clone()].map(|px| sq_err(&px, &out.rgb, &moved.rgb)),
        psnr_all: psnr(all_px.iter().copied(), |i| rgb(&out.rgb, i), |i| rgb(&moved.rgb, i)),
        holes: out.stats.unfilled as f64 / n as f64,
        unobserved_marked: if unobserved.is_empty() { 1.0 } else { marked as f64 / unobserved.len() as f64 },
        unobserved: unobserved.len(),
        black: out.stats.unfilled as f64 / n as f64,
    }
}

/// The band along the left and right borders where content crosses between cameras (px).
const SEAM_PX: usize = 48;

fn motion(pitch: f64, roll: f64, forward: f64) -> RigMotion {
    RigMotion { pitch_deg: pitch, roll_deg: roll, forward_m: forward, ..RigMotion::default() }
}

/// The paper's recipe on one camera, given the same depth as ours (pixels without depth at the
/// far distance, as a completed depth map would have them).
fn reference(view: &RgbdView, m: &RigMotion, far: f32) -> Rewarped {
    let depth: Vec<f32> = view.depth.iter().map(|d| if *d > 0.0 { *d } else { far }).collect();
    rewarp_camera_reference(&RgbdView { depth: &depth, ..*view }, m).unwrap()
}

fn line(label: &str, f: &[CameraFigure], pick: impl Fn(&CameraFigure) -> f64) -> String {
    let v: Vec<String> = f.iter().map(|x| format!("{:6.2}", pick(x))).collect();
    format!("{label:<26} {}", v.join(" "))
}

/// Of the objects' true pixels in `renders`, how many lie inside the projected corners of their
/// boxes moved by `m` (through the nominal cameras): (inside, total, worst share of an object
/// with ≥ 50 px, object-camera pairs with a corner behind the camera).
fn label_enclosure(
    cams: &[PinholeCamera],
    renders: &[CameraRgbd],
    boxes: &[(u16, Box3)],
    m: &RigMotion,
) -> (usize, usize, f64, usize) {
    let (mut inside_all, mut total, mut worst, mut skipped) = (0, 0, 1.0f64, 0);
    for (cam, r) in cams.iter().zip(renders) {
        let w = cam.width_px as usize;
        for (instance, b) in boxes {
            let px: Vec<usize> = (0..r.ids.len()).filter(|i| r.ids[*i] == *instance).collect();
            if px.is_empty() {
                continue;
            }
            let labelled: Box3 = m.move_box(b).cast_frame();
            let Some(hull) = projected_hull(cam, &labelled) else {
                skipped += 1;
                continue;
            };
            let inside =
                px.iter().filter(|i| in_hull(&hull, (*i % w) as f64 + 0.5, (*i / w) as f64 + 0.5)).count();
            inside_all += inside;
            total += px.len();
            if px.len() >= 50 {
                worst = worst.min(inside as f64 / px.len() as f64);
            }
        }
    }
    (inside_all, total, worst, skipped)
}

#[test]
fn rotations_and_shifts_match_the_true_render_from_the_moved_rig() {
    let f = scene_figures(&database(), INDEX, &[]);
    f.assert_own_cameras();
}

#[test]
fn the_neighbouring_frames_fill_what_the_moved_rig_uncovers() {
    let f = scene_figures(&long_database(), LONG_INDEX, &LONG_NEIGHBOURS);
    f.assert_frames();
}

/// Every motion of the test re-rendered, each figure printed; what the assertions need.
fn scene_figures(db: &std::path::Path, index: usize, offsets: &[isize]) -> SceneFigures {
    let db = Database::open(db).unwrap();
    let scene = db.load_scene(index, false).unwrap();
    let truth = Truth::new(&scene.segment, scene.frame, offsets);
    let true_frames: Vec<RgbdView> = truth
        .neighbours
        .iter()
        .map(|(c, r)| RgbdView { cam: c, rgb: &r.rgb, depth: &r.depth, ids: &r.ids })
        .collect();
    let statics: Vec<CameraRgbd> = offsets
        .iter()
        .flat_map(|j| {
            db.static_views(
                index.checked_add_signed(*j).unwrap(),
                index,
                RigConfig::default().neighbour_decimation,
            )
            .unwrap()
        })
        .collect();
    let built_frames: Vec<RgbdView> = statics.iter().map(CameraRgbd::view).collect();
    let params = RewarpParams::default();
    let views = truth.views();
    let stored: Vec<RgbdView> = scene.cameras.iter().map(CameraRgbd::view).collect();
    let motions = [
        ("pitch +2", motion(2.0, 0.0, 0.0), true),
        ("pitch -2", motion(-2.0, 0.0, 0.0), true),
        ("roll +2", motion(0.0, 2.0, 0.0), true),
        ("roll -2", motion(0.0, -2.0, 0.0), true),
        ("fwd +2", motion(0.0, 0.0, 2.0), false),
        ("fwd -2", motion(0.0, 0.0, -2.0), false),
        ("p+1 r-1 f+1", motion(1.0, -1.0, 1.0), false),
        ("p-2 r+2 f-2", motion(-2.0, 2.0, -2.0), false),
    ];
    println!("per camera (FRONT FRONT_LEFT FRONT_RIGHT SIDE_LEFT SIDE_RIGHT); PSNR dB over non-sky pixels");
    let mut rotation_covis = Vec::new();
    let mut shift_holes = Vec::new();
    let (mut unobserved, mut marked) = (0usize, 0f64);
    let mut ours_vs_paper = Vec::new();
    let mut seams = Vec::new();
    let (mut label_inside, mut label_total, mut label_worst, mut label_skipped) =
        (0usize, 0usize, 1.0f64, 0usize);
    // Shifts and combined motions, with the neighbouring frames: all-pixel PSNR with the built
    // depth per (camera, motion); rotations' co-visible PSNR with them; truly unobserved pixels
    // per camera without and with the frames, and with a parked ego's frames.
    let (mut shift_all_built, mut rotation_covis_frames) = (Vec::new(), Vec::new());
    let mut unseen_table: Vec<[[usize; 5]; 4]> = Vec::new();
    let mut shift_all_built_own = Vec::new();
    let (mut unobserved_frames, mut marked_frames) = (0usize, 0f64);
    let (mut bbox_inside, mut bbox_total, mut bbox_filled) = (0usize, 0usize, 0usize);
    let (mut bbox_inside_observed, mut bbox_observed) = (0usize, 0usize);
    let vehicle_from_world = truth.world_from_vehicle.inverse();
    let boxes: Vec<(u16, Box3)> =
        truth.objects.iter().map(|o| (o.instance, o.box3.transformed(&vehicle_from_world))).collect();
    for (label, m, rotation) in &motions {
        let moved = truth.moved(m);
        let ours = rewarp_ring(&views, m, &truth.ground, &params).unwrap();
        let built = rewarp_ring(&stored, m, &scene.ground, &params).unwrap();
        let true_boxes: Vec<Box3> = boxes.iter().map(|(_, b)| *b).collect();
        let scene_boxes: Vec<Box3> = scene.movable.iter().map(|(_, b, _)| *b).collect();
        let ours_frames = rewarp_ring_with(
            &views,
            &Neighbours { views: &true_frames, objects: &true_boxes, decimation: 1 },
            m,
            &truth.ground,
            &params,
        )
        .unwrap();
        let built_frames_out = rewarp_ring_with(
            &stored,
            &Neighbours {
                views: &built_frames,
                objects: &scene_boxes,
                decimation: RigConfig::default().neighbour_decimation,
            },
            m,
            &scene.ground,
            &params,
        )
        .unwrap();
        let paper: Vec<Rewarped> = views.par_iter().map(|v| reference(v, m, params.far_m)).collect();
        let covis: Vec<Vec<Option<Seen>>> = (0..truth.cams.len())
            .into_par_iter()
            .map(|k| covisible(&truth, k, &m.moved_camera(&truth.cams[k]), &moved[k]))
            .collect();
        let of = |outs: &[Rewarped]| -> Vec<CameraFigure> {
            outs.iter()
                .zip(&moved)
                .zip(&covis)
                .enumerate()
                .map(|(k, ((o, t), c))| figure(k, o, t, c, false))
                .collect()
        };
        let of_frames = |outs: &[Rewarped]| -> Vec<CameraFigure> {
            outs.iter()
                .zip(&moved)
                .zip(&covis)
                .enumerate()
                .map(|(k, ((o, t), c))| figure(k, o, t, c, true))
                .collect()
        };
        let (f_ours, f_built, f_paper) = (of(&ours), of(&built), of(&paper));
        let (f_ours_frames, f_built_frames) = (of_frames(&ours_frames), of_frames(&built_frames_out));
        println!("{}", line("  ours covis (true depth)", &f_ours, |f| f.psnr_covis));
        println!("{}", line("  ours only a neighbour saw", &f_ours, |f| f.psnr_neighbour));
        println!("{}", line("  ours some camera saw", &f_ours, |f| f.psnr_seen));
        println!("{}", line("    pixels only a neighbour saw", &f_ours, |f| f.neighbour as f64));
        println!("{}", line("    within 48 px of a seam", &f_ours, |f| f.psnr_seam));
        println!("{}", line("    interior", &f_ours, |f| f.psnr_interior));
        println!("{}", line("  ours all", &f_ours, |f| f.psnr_all));
        println!("{}", line("  ours covis (built depth)", &f_built, |f| f.psnr_covis));
        println!("{}", line("  ours all (built depth)", &f_built, |f| f.psnr_all));
        println!("{}", line("  paper covis", &f_paper, |f| f.psnr_covis));
        println!("{}", line("  paper all", &f_paper, |f| f.psnr_all));
        println!("{}", line("  paper black %", &f_paper, |f| 100.0 * f.black));
        println!("{}", line("  ours holes after fill %", &f_ours, |f| 100.0 * f.holes));
        println!("{}", line("  unobserved marked %", &f_ours, |f| 100.0 * f.unobserved_marked));
        println!("{}", line("  + frames covis (true depth)", &f_ours_frames, |f| f.psnr_covis));
        println!("{}", line("  + frames all (true depth)", &f_ours_frames, |f| f.psnr_all));
        println!("{}", line("  + frames covis (built depth)", &f_built_frames, |f| f.psnr_covis));
        println!("{}", line("  + frames all (built depth)", &f_built_frames, |f| f.psnr_all));
        println!(
            "{}",
            line("  + frames unobserved marked %", &f_ours_frames, |f| 100.0 * f.unobserved_marked)
        );
        let count = |keep: &dyn Fn(Seen) -> bool| -> [usize; 5] {
            std::array::from_fn(|k| covis[k].iter().filter(|c| c.is_some_and(keep)).count())
        };
        let non_sky = count(&|_| true);
        let unseen_own = count(&|c| matches!(c, Seen::OtherFrame | Seen::Nobody));
        let unseen_frames = count(&|c| c == Seen::Nobody);
        let parked: [usize; 5] = std::array::from_fn(|k| {
            unseen_own[k] - parked_gain(&truth, &m.moved_camera(&truth.cams[k]), &moved[k], &covis[k])
        });
        let pct = |v: [usize; 5]| -> String {
            (0..5)
                .map(|k| format!("{:6.2}", 100.0 * v[k] as f64 / non_sky[k].max(1) as f64))
                .collect::<Vec<_>>()
                .join(" ")
        };
        println!("  truly unobserved % of non-sky: own frame {}", pct(unseen_own));
        println!("                     + neighbouring frames {}", pct(unseen_frames));
        println!("                  + a parked ego's frames {}", pct(parked));
        unseen_table.push([non_sky, unseen_own, unseen_frames, parked]);
        // 2D boxes from the ids of the re-render with the frames (observed pixels only) against
        // the objects' true pixels in the moved render.
        for (k, (o, t)) in ours_frames.iter().zip(&moved).enumerate() {
            let w = truth.cams[k].width_px as usize;
            for (instance, _) in &boxes {
                let mine: Vec<usize> = (0..o.ids.len()).filter(|i| o.ids[*i] == *instance).collect();
                let true_px: Vec<usize> = (0..t.ids.len()).filter(|i| t.ids[*i] == *instance).collect();
                if true_px.is_empty() {
                    continue;
                }
                bbox_filled += mine.iter().filter(|i| !o.observed[**i]).count();
                let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
                for i in &mine {
                    (x0, y0, x1, y1) = (x0.min(i % w), y0.min(i / w), x1.max(i % w + 1), y1.max(i / w + 1));
                }
                let inside = |i: usize| (x0..x1).contains(&(i % w)) && (y0..y1).contains(&(i / w));
                bbox_total += true_px.len();
                bbox_inside += true_px.iter().filter(|i| inside(**i)).count();
                let observed: Vec<usize> = true_px.iter().copied().filter(|i| o.observed[*i]).collect();
                bbox_observed += observed.len();
                bbox_inside_observed += observed.iter().filter(|i| inside(**i)).count();
            }
        }
        // The moved labels against the objects' true pixels from the moved rig, through the
        // nominal calibrations (what the detector is given).
        let l = label_enclosure(&truth.cams, &moved, &boxes, m);
        // The same boxes tilted with the rig (what a 7-number label cannot say): the nominal
        // boxes through the moved cameras.
        let moved_cams: Vec<PinholeCamera> = truth.cams.iter().map(|c| m.moved_camera(c)).collect();
        let tilted = label_enclosure(&moved_cams, &moved, &boxes, &RigMotion::default());
        println!(
            "  labels: upright moved boxes enclose {:.2} % (worst object {:.1} %); tilted with the rig {:.2} % (worst {:.1} %)",
            100.0 * l.0 as f64 / l.1 as f64,
            100.0 * l.2,
            100.0 * tilted.0 as f64 / tilted.1 as f64,
            100.0 * tilted.2
        );
        (label_inside, label_total, label_skipped) =
            (label_inside + l.0, label_total + l.1, label_skipped + l.3);
        label_worst = label_worst.min(l.2);
        if label.starts_with("roll") {
            let pool = |j: usize| pooled_psnr(f_ours.iter().map(|f| f.pooled[j]));
            let (seam, interior, neighbour) = (pool(0), pool(1), pool(2));
            println!(
                "  all cameras: seam bands {seam:.2} dB, interior {interior:.2} dB, pixels only a neighbour saw {neighbour:.2} dB"
            );
            seams.push((seam, interior, neighbour));
        }
        for ((b, o), own) in f_built_frames.iter().zip(&f_ours_frames).zip(&f_built) {
            if *rotation {
                rotation_covis_frames.push(o.psnr_covis);
            } else {
                shift_all_built.push(b.psnr_all);
                shift_all_built_own.push(own.psnr_all);
            }
            unobserved_frames += o.unobserved;
            marked_frames += o.unobserved_marked * o.unobserved as f64;
        }
        for (o, p) in f_ours.iter().zip(&f_paper) {
            if *rotation {
                rotation_covis.push(o.psnr_covis);
            } else {
                shift_holes.push(o.holes);
            }
            unobserved += o.unobserved;
            marked += o.unobserved_marked * o.unobserved as f64;
            ours_vs_paper.push((o.psnr_covis - p.psnr_covis, o.psnr_all - p.psnr_all));
        }
    }
    let marked_share = marked / unobserved.max(1) as f64;
    println!("rotations: co-visible PSNR {} (per camera and motion)", summary(&rotation_covis));
    println!(
        "all motions: truly unobserved non-sky pixels {unobserved}, marked unobserved {:.1} %",
        100.0 * marked_share
    );
    let covis_not_better = ours_vs_paper.iter().filter(|(c, _)| *c <= 0.0).count();
    let all_not_better = ours_vs_paper.iter().filter(|(_, a)| *a <= 0.0).count();
    let mean_gain =
        |k: usize| ours_vs_paper.iter().map(|p| [p.0, p.1][k]).sum::<f64>() / ours_vs_paper.len() as f64;
    println!(
        "ours − paper over {} (camera, motion) pairs: co-visible {:+.2} dB on average, not better in {covis_not_better}; all pixels {:+.2} dB on average, not better in {all_not_better}",
        ours_vs_paper.len(),
        mean_gain(0),
        mean_gain(1)
    );
    let label_share = label_inside as f64 / label_total.max(1) as f64;
    let nominal = label_enclosure(&truth.cams, &truth.nominal, &boxes, &RigMotion::default());
    println!(
        "nominal labels (the synthetic truth's own fit, for scale): {:.2} % inside, worst object with ≥ 50 px {:.1} %",
        100.0 * nominal.0 as f64 / nominal.1 as f64,
        100.0 * nominal.2
    );
    println!(
        "moved labels: {:.2} % of {label_total} true object pixels inside their box's projected corners (worst object with ≥ 50 px {:.1} %; {label_skipped} object-camera pairs with a corner behind the camera left out)",
        100.0 * label_share,
        100.0 * label_worst
    );
    let marked_frames_share = marked_frames / unobserved_frames.max(1) as f64;
    println!(
        "with the neighbouring frames: truly unobserved non-sky pixels {unobserved_frames}, marked unobserved {:.1} %",
        100.0 * marked_frames_share
    );
    println!(
        "shifts and combined motions, all pixels, built depth: own cameras {}; with the frames {}",
        summary(&shift_all_built_own),
        summary(&shift_all_built)
    );
    println!("rotations with the frames: co-visible PSNR {}", summary(&rotation_covis_frames));
    let bbox_share = bbox_inside_observed as f64 / bbox_observed.max(1) as f64;
    println!(
        "2D boxes of the observed ids (with the frames): {:.2} % of the {bbox_total} true object pixels inside ({:.2} % of the {bbox_observed} on observed pixels); {bbox_filled} id pixels on made-up pixels",
        100.0 * bbox_inside as f64 / bbox_total.max(1) as f64,
        100.0 * bbox_share
    );
    // Pixels no camera saw that the re-render claims (the mesh of a near surface seen edge-on).
    let false_observed = [
        (unobserved as f64 * (1.0 - marked_share)).round() as usize,
        (unobserved_frames as f64 * (1.0 - marked_frames_share)).round() as usize,
    ];
    println!(
        "truly unobserved pixels the re-render marks observed: own cameras {}, with the frames {}",
        false_observed[0], false_observed[1]
    );
    let total = |k: usize| -> usize { unseen_table.iter().map(|r| r[k].iter().sum::<usize>()).sum() };
    let unseen = [total(1), total(2), total(3)];
    println!(
        "truly unobserved over all motions and cameras: own frame {}, with the neighbouring frames {}, with a parked ego's frames {} (of {} non-sky pixels)",
        unseen[0],
        unseen[1],
        unseen[2],
        total(0)
    );
    SceneFigures {
        rotation_covis,
        rotation_covis_frames,
        shift_holes,
        shift_all_built,
        shift_all_built_own,
        label_share,
        seams,
        marked_share,
        all_not_better,
        covis_gain: mean_gain(0),
        bbox_share,
        bbox_filled,
        unseen,
        false_observed,
    }
}

/// What the assertions of the two tests read.
struct SceneFigures {
    rotation_covis: Vec<f64>,
    rotation_covis_frames: Vec<f64>,
    shift_holes: Vec<f64>,
    shift_all_built: Vec<f64>,
    shift_all_built_own: Vec<f64>,
    label_share: f64,
    seams: Vec<(f64, f64, f64)>,
    marked_share: f64,
    all_not_better: usize,
    covis_gain: f64,
    bbox_share: f64,
    bbox_filled: usize,
    /// Truly unobserved non-sky pixels: own frame, with the neighbouring frames, with a parked
    /// ego's.
    unseen: [usize; 3],
    /// Truly unobserved pixels marked observed: own cameras, with the frames.
    false_observed: [usize; 2],
}

impl SceneFigures {
    /// The re-render from the sample's own cameras.
    fn assert_own_cameras(&self) {
        let r = &self.rotation_covis;
        assert!(r.iter().all(|p| *p >= 30.0), "a rotation below 30 dB co-visible: {r:?}");
        let h = &self.shift_holes;
        assert!(h.iter().all(|h| *h <= 0.005), "holes after the fill: {h:?}");
        assert!(self.label_share >= 0.99, "moved labels enclose {} of the true pixels", self.label_share);
        for (seam, interior, neighbour) in &self.seams {
            assert!(
                seam >= interior,
                "after a roll the seam bands ({seam} dB) are worse than the interior ({interior} dB)"
            );
            assert!(*neighbour >= 30.0, "content only a neighbour saw comes out at {neighbour} dB");
        }
        let m = self.marked_share;
        assert!(m >= 0.95, "observed mask marks {m} of the unobserved pixels");
        assert_eq!(self.all_not_better, 0, "the paper's recipe is not worse on all pixels everywhere");
        assert!(self.covis_gain > 1.0, "co-visible gain over the paper only {} dB", self.covis_gain);
    }

    /// The re-render with the neighbouring frames as further sources: what they see they add,
    /// nothing they add is claimed where nobody saw, no label on a made-up pixel, and the
    /// pixels get closer to the truth.
    fn assert_frames(&self) {
        let [own_false, frames_false] = self.false_observed;
        assert!(frames_false <= own_false, "the frames claim unseen pixels: {frames_false} > {own_false}");
        assert_eq!(self.bbox_filled, 0, "object ids on made-up pixels");
        assert!(self.bbox_share >= 0.99, "2D boxes hold {} of the observed object pixels", self.bbox_share);
        assert!(self.label_share >= 0.99, "moved labels enclose {} of the true pixels", self.label_share);
        let [own, frames, parked] = self.unseen;
        assert!(frames * 2 < own, "the frames see too little of what the frame did not: {frames} of {own}");
        assert!(parked <= own, "a parked ego's frames cannot add unobserved pixels");
        let (with, without) = (&self.shift_all_built, &self.shift_all_built_own);
        assert!(median(with) > median(without) + 0.5, "shift PSNR with the frames: {with:?} vs {without:?}");
        assert!(
            with.iter().zip(without).all(|(a, b)| *a >= b - 0.25),
            "the frames made a camera worse: {with:?} vs {without:?}"
        );
        assert!(
            median(&self.rotation_covis_frames) >= median(&self.rotation_covis) - 0.1,
            "the frames cost the rotations co-visible PSNR"
        );
    }
}
