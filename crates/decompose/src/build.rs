//! `ringaug build`: segments in, scene and object databases out.

use crate::config::BuildConfig;
use crate::depth::{CompletionParams, complete, ground_depth, sparse_depth};
use crate::empty::{box_exits, empty_depth, inpaint};
use crate::grid::{Grid, dilate_mask};
use crate::masks::{object_masks, projected_areas};
use crate::objects::{CameraContribution, build_model};
pub use crate::products::{CameraProducts, FrameProducts, FreespaceInput, ObjectProducts};
use crate::rectify::{RectifyMap, decode_for, working_camera};
use rayon::prelude::*;
use ringaug_core::CameraRgbd;
use ringaug_db::model::ModelParams;
use ringaug_db::pack::{DbError, PackWriter, npy, write_json};
use ringaug_db::records::{
    CameraRecord, EmptyPatch, FrameRecord, LabelRecord, ObjectIndex, ObjectRecord, QualityFigures,
    REMOVAL_DILATION_PX, SceneIndex, sparse_label_frames,
};
use ringaug_db::{Manifest, SegmentEntry};
use ringaug_decode::encode::{EncodeError, PngLevel, depth_png, jpeg_rgb, png_gray8, png_gray16};
use ringaug_decode::{
    CameraName, FrameReader, ObjectClass, PointColumns, ReaderOptions, RingFrame, point_positions,
};
use ringaug_freespace::{
    FrameInput, FreespaceBuilder, FreespaceConfig, GroundConfig, HistoryRule, HistoryWindow, ReadyFrame,
    fit_ground,
};
use ringaug_geometry::{Box3, PinholeCamera, Point3, Vehicle};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why a segment could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// Reading the segment failed.
    #[error(transparent)]
    Decode(#[from] ringaug_decode::DecodeError),
    /// The database could not be written.
    #[error(transparent)]
    Db(#[from] DbError),
    /// A frame could not be processed.
    #[error("{path}: frame {index}: {message}", path = path.display())]
    Frame {
        /// The segment file.
        path: PathBuf,
        /// Frame index.
        index: usize,
        /// Why.
        message: String,
    },
    /// The configuration is unusable.
    #[error("configuration: {0}")]
    Config(String),
    /// Reading a segment of another format failed (the message names the file and record).
    #[error("{0}")]
    Read(Box<dyn std::error::Error + Send + Sync>),
}

/// The settings of every stage a build runs.
#[derive(Clone, Debug, Default)]
pub struct Stages {
    /// Decomposition.
    pub build: BuildConfig,
    /// Ground plane fit.
    pub ground: GroundConfig,
    /// Freespace maps.
    pub freespace: FreespaceConfig,
}

/// Mask edges are re-decided by colour within this band (px at the working resolution).
const MASK_EDGE_BAND_PX: usize = 2;

/// Mask edges are first re-decided by the LiDAR returns within this radius (px), over this band
/// (px) around the depth-based edge: the completed depth bleeds up to ~4 px across silhouettes.
const LIDAR_EDGE_BAND_PX: usize = 4;
const LIDAR_EDGE_RADIUS_PX: usize = 8;

/// Rectification maps per camera and the freespace builder, reused across the frames of a
/// segment.
#[derive(Default)]
pub struct MapCache {
    maps: std::sync::Mutex<BTreeMap<CameraName, std::sync::Arc<RectifyMap>>>,
    freespace: std::sync::Mutex<ringaug_freespace::BuilderCache>,
}

impl MapCache {
    fn freespace(
        &self,
        cfg: &FreespaceConfig,
        cameras: &[ringaug_geometry::WaymoCameraModel],
    ) -> Result<std::sync::Arc<ringaug_freespace::FreespaceBuilder>, ringaug_freespace::FreespaceError> {
        self.freespace.lock().unwrap_or_else(std::sync::PoisonError::into_inner).get(cfg, cameras)
    }

    fn get(
        &self,
        name: CameraName,
        source: &ringaug_geometry::WaymoCameraModel,
        target: &PinholeCamera,
    ) -> std::sync::Arc<RectifyMap> {
        let mut maps = self.maps.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(m) = maps.get(&name)
            && m.source == *source
            && m.target == *target
        {
            return m.clone();
        }
        let m = std::sync::Arc::new(RectifyMap::new(source, target));
        maps.insert(name, m.clone());
        m
    }
}

fn import_path(dir: &Path, segment: &str, index: usize, cam: CameraName) -> PathBuf {
    dir.join(segment).join(format!("{index:06}_{cam}.png"))
}

/// An imported image (any format `image` reads), checked to be at the working size.
fn read_working_size(path: &Path, w: usize, h: usize) -> Result<image::DynamicImage, String> {
    let img = image::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if (img.width() as usize, img.height() as usize) != (w, h) {
        return Err(format!(
            "{}: {}x{} does not match the working size {w}x{h}",
            path.display(),
            img.width(),
            img.height()
        ));
    }
    Ok(img)
}

/// An imported 16-bit grey PNG at the working size.
fn read_luma16(
    path: &Path,
    w: usize,
    h: usize,
) -> Result<image::ImageBuffer<image::Luma<u16>, Vec<u16>>, String> {
    Ok(read_working_size(path, w, h)?.into_luma16())
}

/// An imported inpainted image as sRGB8 at the working size.
fn read_rgb_png(path: &Path, w: usize, h: usize) -> Result<Vec<u8>, String> {
    Ok(read_working_size(path, w, h)?.into_rgb8().into_raw())
}

fn read_depth_png(path: &Path, w: usize, h: usize) -> Result<Grid<f32>, String> {
    let img = read_luma16(path, w, h)?;
    Ok(Grid { width: w, height: h, data: img.pixels().map(|p| f32::from(p[0]) / 256.0).collect() })
}

/// A camera's panoptic label PNG (Waymo's `semantic × divisor + instance`, 16-bit grey) as
/// row-major values with its width and height.
pub fn decode_panoptic(png: &[u8]) -> Result<(Vec<u16>, usize, usize), String> {
    let img = image::load_from_memory(png).map_err(|e| e.to_string())?.into_luma16();
    let (w, h) = (img.width() as usize, img.height() as usize);
    Ok((img.into_raw(), w, h))
}

fn read_mask_png(path: &Path, w: usize, h: usize, labels: usize) -> Result<Grid<u16>, String> {
    let img = read_luma16(path, w, h)?;
    let data: Vec<u16> = img.pixels().map(|p| p[0]).collect();
    if let Some(bad) = data.iter().find(|v| usize::from(**v) > labels) {
        return Err(format!(
            "{}: mask value {bad} but the frame has {labels} movable labels",
            path.display()
        ));
    }
    Ok(Grid { width: w, height: h, data })
}

/// The points inside each box, through BEV buckets of the points (2 m cells over the boxes'
/// extent, filled by a counting sort) so that each box only tests the points near it.
fn points_in_boxes(points: &[Point3<Vehicle>], boxes: &[Box3]) -> Vec<Vec<Point3<Vehicle>>> {
    const CELL_M: f64 = 2.0;
    const MAX_CELLS: f64 = 1.0e6;
    let reach = |b: &Box3| b.length.hypot(b.width) / 2.0 + 0.1;
    let usable = |b: &Box3| b.center.coords.is_finite() && reach(b).is_finite();
    let finite: Vec<&Box3> = boxes.iter().filter(|b| usable(b)).collect();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for b in &finite {
        let r = reach(b);
        (x0, y0) = (x0.min(b.center.x() - r), y0.min(b.center.y() - r));
        (x1, y1) = (x1.max(b.center.x() + r), y1.max(b.center.y() + r));
    }
    if finite.is_empty() {
        return vec![Vec::new(); boxes.len()];
    }
    // Wider cells when the boxes spread absurdly far (bad labels must not exhaust memory).
    let cell_m = CELL_M.max(((x1 - x0) * (y1 - y0) / MAX_CELLS).sqrt());
    let (nx, ny) = (((x1 - x0) / cell_m).floor() as usize + 1, ((y1 - y0) / cell_m).floor() as usize + 1);
    let key = |x: f64, y: f64| -> Option<usize> {
        let (fx, fy) = ((x - x0) / cell_m, (y - y0) / cell_m);
        (fx >= 0.0 && fy >= 0.0 && fx < nx as f64 && fy < ny as f64).then(|| fx as usize * ny + fy as usize)
    };
    // Counting sort of the point indices by cell: `start[k]..start[k + 1]` of `order`.
    let keys: Vec<Option<usize>> = points.iter().map(|p| key(p.x(), p.y())).collect();
    let mut start = vec![0u32; nx * ny + 1];
    for k in keys.iter().flatten() {
        start[k + 1] += 1;
    }
    for k in 0..nx * ny {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut order = vec![0u32; start[nx * ny] as usize];
    for (i, k) in keys.iter().enumerate() {
        if let Some(k) = k {
            order[fill[*k] as usize] = i as u32;
            fill[*k] += 1;
        }
    }
    boxes
        .par_iter()
        .map(|b| {
            if !usable(b) {
                return Vec::new();
            }
            let r = reach(b);
            let cell = |v: f64, lo: f64, n: usize| (((v - lo) / cell_m).floor().max(0.0) as usize).min(n - 1);
            let (cx0, cx1) = (cell(b.center.x() - r, x0, nx), cell(b.center.x() + r, x0, nx));
            let (cy0, cy1) = (cell(b.center.y() - r, y0, ny), cell(b.center.y() + r, y0, ny));
            let mut inside = Vec::new();
            for cx in cx0..=cx1 {
                for cy in cy0..=cy1 {
                    let k = cx * ny + cy;
                    for &i in &order[start[k] as usize..start[k + 1] as usize] {
                        let p = points[i as usize];
                        if b.contains(p) {
                            inside.push((i, p));
                        }
                    }
                }
            }
            // Keep the points in their original order.
            inside.sort_unstable_by_key(|(i, _)| *i);
            inside.into_iter().map(|(_, p)| p).collect()
        })
        .collect()
}

/// Process one frame: rectify, complete depth, fit the ground, mask, model and remove objects.
pub fn process_frame(
    frame: &RingFrame,
    index: usize,
    stages: &Stages,
    maps: &MapCache,
) -> Result<FrameProducts, String> {
    process_frame_with(frame, index, stages, maps, true)
}

/// [`process_frame`], the empty scenes' removed pixels inpainted now (`inpaint`) or left to the
/// fill that follows ([`CameraProducts::empty_inpainted`]).
fn process_frame_with(
    frame: &RingFrame,
    index: usize,
    stages: &Stages,
    maps: &MapCache,
    inpaint_now: bool,
) -> Result<FrameProducts, String> {
    let cfg = &stages.build;
    let points: Vec<Point3<Vehicle>> = point_positions(frame).map_err(|e| e.to_string())?;
    let labels: Vec<(usize, Box3)> = frame
        .labels
        .iter()
        .enumerate()
        .filter(|(_, l)| l.class.is_movable())
        .map(|(i, l)| (i, l.box3))
        .collect();
    let boxes: Vec<Box3> = labels.iter().map(|(_, b)| *b).collect();
    let classes: Vec<ObjectClass> = labels.iter().map(|(i, _)| frame.labels[*i].class).collect();
    let ground = fit_ground(&points, &boxes, &stages.ground);
    // LiDAR points inside each movable box (the masks' seeds and the anchors of eq. 1–2).
    let in_box = points_in_boxes(&points, &boxes);
    let seeds: Vec<usize> = in_box.iter().map(Vec::len).collect();
    let columns = PointColumns::from_positions(&points);
    let params = CompletionParams {
        max_depth_m: cfg.max_depth_m as f32,
        dilation_radius_px: cfg.dilation_radius_px as i32,
        hole_fill_radius_px: cfg.hole_fill_radius_px as usize,
    };
    let cameras: Vec<CameraProducts> = frame
        .cameras
        .values()
        .collect::<Vec<_>>()
        .par_iter()
        .map(|view| {
            let target = working_camera(&view.model, cfg.working_width_px);
            let (src, model) = decode_for(view, &target).map_err(|e| e.to_string())?;
            let map = maps.get(view.name, &model, &target);
            let image = map.apply(&src);
            let (w, h) = (target.width_px as usize, target.height_px as usize);
            let ground_d = ground_depth(&target, &ground, params.max_depth_m);
            let sparse = sparse_depth(&columns, &target);
            // The LiDAR returns the camera can see (see-through ones removed): the masks' edges
            // and the empty scenes' far backgrounds are checked against them.
            let seen = crate::depth::remove_see_through(&sparse, 3, 6);
            let depth = match &cfg.import.depth {
                Some(dir) => read_depth_png(&import_path(dir, &frame.segment, index, view.name), w, h)?,
                None => complete(&sparse, &image, Some(&ground_d), &params),
            };
            // The mask, and the depth-based one the cut started from (the removal takes both: an
            // object pixel the cut let go must not stay in the empty scene).
            let (mask, depth_mask) = match &cfg.import.masks {
                Some(dir) => (
                    read_mask_png(&import_path(dir, &frame.segment, index, view.name), w, h, boxes.len())?,
                    None,
                ),
                None => {
                    let mut m = object_masks(
                        &target,
                        &depth,
                        &boxes,
                        &seeds,
                        cfg.mask_box_margin_m,
                        cfg.mask_ground_clearance_m,
                    );
                    crate::masks::refine_with_lidar(
                        &mut m,
                        &image,
                        &seen,
                        &target,
                        &boxes,
                        LIDAR_EDGE_BAND_PX,
                        LIDAR_EDGE_RADIUS_PX,
                        cfg.mask_box_margin_m,
                        cfg.mask_ground_clearance_m,
                    );
                    crate::masks::refine_with_colour(&mut m, &image, &target, &boxes, MASK_EDGE_BAND_PX);
                    let depth_mask = m.clone();
                    crate::masks::segment_with_cut(
                        &mut m,
                        &image,
                        &seen,
                        &target,
                        &boxes,
                        cfg.mask_box_margin_m,
                        cfg.mask_ground_clearance_m,
                        &crate::masks::CutParams::default(),
                    );
                    // Waymo's own panoptic labels, where the frame has them, take precedence
                    // (for the removal too: only the boxes without a segment keep their
                    // depth-based pixels there).
                    match &view.panoptic {
                        Some(p) => {
                            let (labels, pw, ph) = decode_panoptic(&p.png)
                                .map_err(|e| format!("camera {}: panoptic label: {e}", view.name))?;
                            let scale = pw as f64 / f64::from(model.width_px);
                            let rectified = map.apply_nearest_u16(&labels, pw, ph, scale);
                            let divisor = u16::try_from(p.divisor).unwrap_or(1000);
                            let panoptic = |fallback: &Grid<u16>| {
                                crate::masks::panoptic_masks(
                                    &target, &rectified, divisor, &boxes, &classes, fallback,
                                )
                            };
                            (panoptic(&m), Some(panoptic(&depth_mask)))
                        }
                        None => (m, Some(depth_mask)),
                    }
                }
            };
            let removed = Grid {
                width: w,
                height: h,
                data: (0..w * h)
                    .map(|i| {
                        u8::from(mask.data[i] != 0 || depth_mask.as_ref().is_some_and(|d| d.data[i] != 0))
                    })
                    .collect(),
            };
            let removed = dilate_mask(&removed, REMOVAL_DILATION_PX);
            let exit_depth = box_exits(&target, &boxes, &depth, &removed);
            let empty_depth = empty_depth(&depth, &removed, &ground_d, &exit_depth, &seen);
            let (empty_image, empty_inpainted) = match &cfg.import.inpainted {
                Some(dir) => (read_rgb_png(&import_path(dir, &frame.segment, index, view.name), w, h)?, true),
                None if inpaint_now => (inpaint(&image, &removed, &empty_depth, &target).into_raw(), true),
                None => (image.as_raw().clone(), false),
            };
            let empty_source =
                Grid {
                    width: w,
                    height: h,
                    data: removed
                        .data
                        .iter()
                        .map(|m| {
                            if *m != 0 {
                                crate::fill::source::INPAINTED
                            } else {
                                crate::fill::source::ORIGINAL
                            }
                        })
                        .collect(),
                };
            let raw = CameraRgbd::new(view.name, target, image.into_raw(), depth.data, mask.data);
            let empty = CameraRgbd::new(view.name, target, empty_image, empty_depth.data, vec![0; w * h]);
            Ok(CameraProducts {
                raw: Arc::new(raw),
                empty,
                empty_inpainted,
                removed: Arc::new(removed),
                empty_source,
                exit_depth,
            })
        })
        .collect::<Result<_, String>>()?;
    // Per camera, each object's mask rectangle and pixel count, in one pass.
    let rects: Vec<MaskRects> = cameras.iter().map(|c| mask_rects(&c.raw.ids)).collect();
    let mut objects = Vec::new();
    let mut rejected = 0;
    for (k, (label_index, b)) in labels.iter().enumerate() {
        let id = u16::try_from(k + 1).unwrap_or(u16::MAX);
        let seen: Vec<(&CameraProducts, Rect, usize)> = cameras
            .iter()
            .zip(&rects)
            .filter_map(|(c, r)| r.get(&id).map(|(rect, n)| (c, *rect, *n)))
            .collect();
        if seen.is_empty() {
            continue;
        }
        let contributions: Vec<CameraContribution<'_>> = seen
            .iter()
            .map(|(c, rect, _)| CameraContribution {
                camera: c.name().index() as u8,
                view: &c.raw,
                rect: *rect,
            })
            .collect();
        let mesh = ModelParams {
            max_depth_step: cfg.mesh_max_depth_step as f32,
            edge_clean_px: cfg.edge_clean_px as usize,
            edge_colour_px: cfg.edge_colour_px as usize,
        };
        let model =
            build_model(id, b, &contributions, &in_box[k], cfg.n_nb, cfg.outlier_dilation_px as usize, &mesh);
        // Over the ring: truncation is the share of the box that some camera sees in its image
        // (an object across a seam is whole); occlusion is its mask pixels over its clipped
        // projected box areas, summed over the cameras it projects into.
        let all_cams: Vec<&PinholeCamera> = cameras.iter().map(|c| c.cam()).collect();
        let truncation = crate::masks::ring_truncation(&all_cams, b);
        let (mask_px, box_px) = cameras
            .iter()
            .zip(&rects)
            .filter_map(|(c, r)| {
                let (_, clipped) = projected_areas(c.cam(), b)?;
                Some((r.get(&id).map_or(0, |(_, n)| *n) as f64, clipped))
            })
            .fold((0.0, 0.0), |(a, b), (m, c)| (a + m, b + c));
        let occlusion = if box_px > 0.0 { mask_px / box_px } else { 0.0 };
        let class = frame.labels[*label_index].class;
        let min_occlusion =
            if class == ObjectClass::Vehicle { cfg.min_occlusion_vehicle } else { cfg.min_occlusion_vru };
        // Over every camera the box projects into: the share of its projection that nearer
        // surfaces hide.
        let (hidden, total) = cameras
            .iter()
            .filter_map(|c| crate::masks::hidden_pixels(c.cam(), &c.raw.depth, &c.raw.ids, id, b))
            .fold((0usize, 0usize), |(h, t), (a, b)| (h + a, t + b));
        let figures = QualityFigures {
            hidden: if total > 0 { hidden as f64 / total as f64 } else { 1.0 },
            depth_m: b.center.coords.truncate().length(),
            truncation,
            occlusion,
            points: model.points.len(),
            rectified_pixels: model.rectified_pixels,
        };
        let keep = figures.depth_m < cfg.max_object_depth_m
            && truncation >= cfg.min_truncation
            && occlusion >= min_occlusion
            && figures.hidden <= cfg.max_hidden_share
            && figures.points >= cfg.min_object_points;
        if keep {
            objects.push(ObjectProducts {
                label: *label_index,
                model,
                cameras: seen.iter().map(|(c, _, _)| c.name()).collect(),
                figures,
            });
        } else {
            rejected += 1;
        }
    }
    let freespace = if points.is_empty() {
        None
    } else {
        let cameras: Vec<_> = frame.cameras.values().map(|c| c.model).collect();
        let builder = maps.freespace(&stages.freespace, &cameras).map_err(|e| format!("freespace: {e}"))?;
        let (input, evidence) = FrameInput::new(
            &builder,
            frame.timestamp_micros,
            frame.global_from_vehicle,
            &columns,
            ground,
            boxes,
        );
        Some(FreespaceInput { frame: input, evidence, builder })
    };
    Ok(FrameProducts { cameras, ground, objects, rejected, freespace })
}

/// A pixel rectangle [x0, x1) × [y0, y1) as (x0, y0, x1, y1).
type Rect = (usize, usize, usize, usize);

/// Per mask id: the rectangle holding its pixels and their count.
type MaskRects = BTreeMap<u16, (Rect, usize)>;

fn mask_rects(mask: &Grid<u16>) -> MaskRects {
    let mut out: MaskRects = BTreeMap::new();
    for r in 0..mask.height {
        for c in 0..mask.width {
            let id = mask.get(c, r);
            if id == 0 {
                continue;
            }
            let e = out.entry(id).or_insert(((c, r, c + 1, r + 1), 0));
            let (x0, y0, x1, y1) = e.0;
            e.0 = (x0.min(c), y0.min(r), x1.max(c + 1), y1.max(r + 1));
            e.1 += 1;
        }
    }
    out
}

fn rows(m: &[f64; 16]) -> [[f64; 4]; 4] {
    [
        [m[0], m[1], m[2], m[3]],
        [m[4], m[5], m[6], m[7]],
        [m[8], m[9], m[10], m[11]],
        [m[12], m[13], m[14], m[15]],
    ]
}

fn write_camera(
    pack: &mut PackWriter,
    c: &CameraProducts,
    cfg: &BuildConfig,
) -> Result<CameraRecord, String> {
    let db = |e: DbError| e.to_string();
    let enc = |e: EncodeError| format!("camera {}: {e}", c.name());
    let (w, h) = (c.cam().width_px, c.cam().height_px);
    let rgb =
        pack.put(&jpeg_rgb(w, h, &c.raw.rgb, cfg.jpeg_quality).map_err(enc)?, "image/jpeg").map_err(db)?;
    let depth = pack
        .put(&depth_png(w, h, &c.raw.depth, PngLevel::FastDecode).map_err(enc)?, "image/png")
        .map_err(db)?;
    let mask =
        pack.put(&png_gray16(w, h, &c.raw.ids, PngLevel::Default).map_err(enc)?, "image/png").map_err(db)?;
    // The empty scene is stored whole wherever it differs from the raw one, rather than as the
    // rectangle of changed pixels over the raw image: loading it then decodes one image and one
    // depth map instead of two of each (the rectangles covered 40% of the bench's frames).
    let empty = if c.raw.ids.iter().all(|&m| m == 0) {
        None
    } else {
        let rgb = pack
            .put(&jpeg_rgb(w, h, &c.empty.rgb, cfg.jpeg_quality).map_err(enc)?, "image/jpeg")
            .map_err(db)?;
        let depth = pack
            .put(&depth_png(w, h, &c.empty.depth, PngLevel::FastDecode).map_err(enc)?, "image/png")
            .map_err(db)?;
        let source = pack
            .put(&png_gray8(w, h, &c.empty_source.data, PngLevel::Default).map_err(enc)?, "image/png")
            .map_err(db)?;
        Some(EmptyPatch { x: 0, y: 0, width: w, height: h, rgb, depth, source: Some(source) })
    };
    Ok(CameraRecord {
        name: c.name().to_string(),
        width: c.cam().width_px,
        height: c.cam().height_px,
        cam2img: c.cam().cam2img(),
        vehicle_from_camera: c.cam().vehicle_from_camera.to_rows(),
        rgb,
        depth,
        mask,
        empty,
    })
}

/// Progress of a build, reported after every frame.
pub trait Progress: Sync {
    /// `done` frames of `segment` finished; `fraction` of its bytes read.
    fn frame(&self, segment: &str, done: usize, fraction: f64);
}

/// Deterministic choice of fully annotated segments for sparse supervision.
pub fn fully_annotated(segment: &str, percent: f64) -> bool {
    let h = crc32c::crc32c(segment.as_bytes());
    f64::from(h % 10_000) < percent * 100.0
}

/// Build one segment into `db`, unless the manifest already has it. Returns the entry.
pub fn build_segment(
    input: &Path,
    db: &Path,
    stages: &Stages,
    sparse: bool,
    progress: &dyn Progress,
) -> Result<SegmentEntry, BuildError> {
    let mut source = V1Source::open(input)?;
    build_segment_from(&mut source, db, stages, sparse, progress)
}

/// Where the frames of one segment come from: a v1 file ([`V1Source`]) or any other reader of
/// ring frames (the CLI's v2 segments).
pub trait FrameSource {
    /// The input's name: in the manifest (`source`, which [`already_built`] compares) and in
    /// errors.
    fn path(&self) -> &Path;
    /// The next frame, `None` after the last.
    fn next_frame(&mut self) -> Option<Result<RingFrame, BuildError>>;
    /// How much of the input has been read, 0 to 1 (for progress).
    fn fraction(&self) -> f64;
}

/// The frames of a v1 TFRecord.
pub struct V1Source {
    path: PathBuf,
    reader: FrameReader,
    total_bytes: u64,
}

impl V1Source {
    /// Open a v1 segment file.
    pub fn open(path: &Path) -> Result<Self, BuildError> {
        let total_bytes = std::fs::metadata(path).map(|m| m.len().max(1)).unwrap_or(1);
        let reader = FrameReader::open(path, ReaderOptions::default())?;
        Ok(V1Source { path: path.to_owned(), reader, total_bytes })
    }
}

impl FrameSource for V1Source {
    fn path(&self) -> &Path {
        &self.path
    }
    fn next_frame(&mut self) -> Option<Result<RingFrame, BuildError>> {
        self.reader.next().map(|r| r.map_err(BuildError::from))
    }
    fn fraction(&self) -> f64 {
        self.reader.offset() as f64 / self.total_bytes as f64
    }
}

/// [`build_segment`] from any [`FrameSource`].
pub fn build_segment_from(
    reader: &mut dyn FrameSource,
    db: &Path,
    stages: &Stages,
    sparse: bool,
    progress: &dyn Progress,
) -> Result<SegmentEntry, BuildError> {
    let cfg = &stages.build;
    cfg.validate().map_err(BuildError::Config)?;
    let input = reader.path().to_owned();
    let input = input.as_path();
    let source = input.display().to_string();
    std::fs::create_dir_all(db.join("scenes"))
        .map_err(|source| DbError::Io { path: db.join("scenes"), source })?;
    std::fs::create_dir_all(db.join("objects"))
        .map_err(|source| DbError::Io { path: db.join("objects"), source })?;
    let maps = MapCache::default();
    let chunk = (rayon::current_num_threads() * 2).max(2);
    let mut segment: Option<String> = None;
    let mut scene_pack: Option<PackWriter> = None;
    let mut object_pack: Option<PackWriter> = None;
    let mut frames = Vec::new();
    let mut objects: Vec<ObjectRecord> = Vec::new();
    // Freespace maps wait for the frames after them (their evidence); they go into the pack
    // after every frame, in frame order, whatever the batch size.
    let mut window: HistoryWindow<(usize, std::sync::Arc<FreespaceBuilder>)> =
        HistoryWindow::new(HistoryRule::of(&stages.freespace));
    let mut freespace_pngs: BTreeMap<usize, Vec<u8>> = BTreeMap::new();
    // The static scenes of the frames the waiting ones' empty scenes may take pixels from.
    let mut statics = crate::fill::FrameWindow::default();
    let mut index = 0usize;
    // Frames wait, processed, until the frames after them that their empty scenes may take
    // pixels from are processed too; then they are filled and written in order.
    let lookahead = cfg.fill_history_frames;
    let mut waiting: std::collections::VecDeque<(usize, RingFrame, FrameProducts)> =
        std::collections::VecDeque::new();
    let params = crate::fill::params_of(cfg);
    loop {
        let batch: Vec<RingFrame> =
            std::iter::from_fn(|| reader.next_frame()).take(chunk).collect::<Result<_, _>>()?;
        let done = batch.is_empty();
        if !done {
            let name = segment.get_or_insert_with(|| batch[0].segment.clone()).clone();
            if scene_pack.is_none() {
                scene_pack = Some(PackWriter::create(&db.join("scenes").join(format!("{name}.pack")))?);
                object_pack = Some(PackWriter::create(&db.join("objects").join(format!("{name}.pack")))?);
            }
            let products: Vec<FrameProducts> = batch
                .par_iter()
                .enumerate()
                .map(|(k, f)| {
                    // The fill below inpaints what no other frame saw, once.
                    process_frame_with(f, index + k, stages, &maps, false).map_err(|message| {
                        BuildError::Frame { path: input.into(), index: index + k, message }
                    })
                })
                .collect::<Result<_, _>>()?;
            let n = batch.len();
            for (k, (f, p)) in batch.into_iter().zip(products).enumerate() {
                if lookahead > 0 {
                    statics.push(crate::fill::StaticFrame::of(index + k, f.global_from_vehicle, &p.cameras));
                }
                waiting.push_back((index + k, f, p));
            }
            index += n;
        }
        // The frames whose sources are all processed (all of them at the end).
        let n_ready = waiting.iter().take_while(|(i, _, _)| done || i + lookahead < index).count();
        let mut batch: Vec<(usize, RingFrame, FrameProducts)> = waiting.drain(..n_ready).collect();
        batch.par_iter_mut().for_each(|(i, f, p)| {
            crate::fill::fill_frame(p, &f.global_from_vehicle, &statics.sources(*i, cfg), &params);
        });
        if let Some(front) = waiting.front() {
            statics.drop_before(front.0.saturating_sub(lookahead));
        }
        let name = segment.clone().unwrap_or_default();
        let (Some(sp), Some(op)) = (scene_pack.as_mut(), object_pack.as_mut()) else { break };
        let mut ready = Vec::new();
        for (i, f, p) in batch {
            if let Some(fs) = p.freespace {
                ready.extend(window.push(fs.frame, fs.evidence, (i, fs.builder)));
            }
            let frame_err = |message: String| BuildError::Frame { path: input.into(), index: i, message };
            let cameras = p
                .cameras
                .iter()
                .map(|c| write_camera(sp, c, cfg))
                .collect::<Result<Vec<_>, _>>()
                .map_err(frame_err)?;
            for o in &p.objects {
                let pts: Vec<u8> = o.model.points.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
                let cols: Vec<u8> = o.model.colours.iter().flatten().copied().collect();
                let feet: Vec<u8> = o.model.footprints_m.iter().flat_map(|v| v.to_le_bytes()).collect();
                let pix: Vec<u8> = o.model.pixels.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
                let n = o.model.points.len();
                let l = &f.labels[o.label];
                let b = &l.box3;
                objects.push(ObjectRecord {
                    track_id: l.id.clone(),
                    class: l.class.as_str().to_string(),
                    box_waymo: b.to_waymo_array(),
                    frame: i,
                    cameras: o.cameras.iter().map(|c| c.to_string()).collect(),
                    figures: o.figures.clone(),
                    sparse_keep: true,
                    points: op.put(&npy("<f4", &[n, 3], &pts), "application/x-npy")?,
                    colours: op.put(&npy("|u1", &[n, 3], &cols), "application/x-npy")?,
                    footprints: op.put(&npy("<f4", &[n], &feet), "application/x-npy")?,
                    pixels: op.put(&npy("<u2", &[n, 3], &pix), "application/x-npy")?,
                });
            }
            frames.push(FrameRecord {
                index: i,
                timestamp_micros: f.timestamp_micros,
                global_from_vehicle: rows(&f.global_from_vehicle.to_row_major()),
                ground_plane: p.ground.to_array(),
                ground_fallback: p.ground.fallback,
                labels: f
                    .labels
                    .iter()
                    .map(|l| LabelRecord {
                        id: l.id.clone(),
                        class: l.class.as_str().to_string(),
                        box_waymo: l.box3.to_waymo_array(),
                        num_lidar_points_in_box: l.num_lidar_points_in_box,
                    })
                    .collect(),
                cameras,
                freespace: None,
            });
            progress.frame(&name, i + 1, reader.fraction());
        }
        freespace_pngs.extend(freespace_maps_of(&ready, input)?);
        if done {
            break;
        }
    }
    freespace_pngs.extend(freespace_maps_of(&window.finish(), input)?);
    let (Some(name), Some(mut sp), Some(op)) = (segment, scene_pack, object_pack) else {
        return Err(BuildError::Frame {
            path: input.into(),
            index: 0,
            message: "segment has no frames".into(),
        });
    };
    let freespace_maps = freespace_pngs.len();
    for (i, png) in freespace_pngs {
        let blob = sp.put(&png, "image/png")?;
        if let Some(f) = frames.iter_mut().find(|f| f.index == i) {
            f.freespace = Some(blob);
        }
    }
    let full = fully_annotated(&name, cfg.sparse_full_percent);
    if sparse && !full {
        mark_sparse(&mut objects, &frames);
    }
    let mut bytes = sp.finish()? + op.finish()?;
    bytes += write_json(
        &db.join("scenes").join(format!("{name}.json")),
        &SceneIndex {
            segment: name.clone(),
            source: source.clone(),
            working_width_px: cfg.working_width_px,
            freespace_cell_m: stages.freespace.cell_m,
            frames,
        },
    )?;
    let mut by_class: BTreeMap<String, usize> = BTreeMap::new();
    for o in &objects {
        *by_class.entry(o.class.clone()).or_default() += 1;
    }
    let n_objects = objects.len();
    let n_frames = index;
    bytes += write_json(
        &db.join("objects").join(format!("{name}.json")),
        &ObjectIndex {
            segment: name.clone(),
            fully_annotated: !sparse || full,
            mesh_max_depth_step: cfg.mesh_max_depth_step,
            objects,
        },
    )?;
    let entry = SegmentEntry {
        segment: name,
        source,
        frames: n_frames,
        objects: n_objects,
        objects_by_class: by_class,
        freespace_maps,
        bytes,
        fully_annotated: !sparse || full,
    };
    Manifest::update(db, |m| {
        m.sparse = sparse;
        m.insert(entry.clone());
    })?;
    Ok(entry)
}

/// The maps of the frames whose evidence is complete, built in parallel: (frame index, PNG).
fn freespace_maps_of(
    ready: &[ReadyFrame<(usize, std::sync::Arc<FreespaceBuilder>)>],
    input: &Path,
) -> Result<Vec<(usize, Vec<u8>)>, BuildError> {
    ready
        .par_iter()
        .map(|r| {
            let (i, builder) = &r.payload;
            let png = r.build(builder).to_png_bytes().map_err(|e| BuildError::Frame {
                path: input.into(),
                index: *i,
                message: format!("freespace: {e}"),
            })?;
            Ok((*i, png))
        })
        .collect()
}

/// Sparse supervision: keep (`sparse_keep`) only the models of the sparse annotations
/// ([`sparse_label_frames`]): a track whose annotated frame gave no model (it failed the quality
/// filters) has none, since no other frame of it is annotated.
pub fn mark_sparse(objects: &mut [ObjectRecord], frames: &[FrameRecord]) {
    let annotated = sparse_label_frames(frames);
    for o in objects.iter_mut() {
        o.sparse_keep = annotated.get(&o.track_id) == Some(&o.frame);
    }
}

/// Whether `db` already holds the segment built from `input`.
pub fn already_built(db: &Path, input: &Path) -> Result<bool, DbError> {
    let m = Manifest::load(db)?;
    let source = input.display().to_string();
    Ok(m.segments.iter().any(|s| s.source == source))
}

/// A progress sink that reports nothing.
pub struct NoProgress;

impl Progress for NoProgress {
    fn frame(&self, _segment: &str, _done: usize, _fraction: f64) {}
}
