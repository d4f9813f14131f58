//! `ringaug export`: the un-augmented frames of a database for validation: every frame's raw
//! scene at the output size with its info file, and the NDS* ground truth and camera rig that
//! `ringaug eval` reads (docs/formats.md, "Validation export").

use crate::epochs::{Keep, lay_out_frame, write_frame, write_json};
use crate::error::{ExportError, io};
use crate::infos::{InfoFile, InfoSample, MetaInfo, SampleMeta};
use crate::layout::ViewLayout;
use crate::nuscenes::{ResultBox, results_json, rig_json, rig_visibility, token};
use crate::views::ViewOptions;
use rayon::prelude::*;
use ringaug_core::{CameraName, ObjectClass, Rig};
use ringaug_eval::Visibility;
use ringaug_geometry::Box3;
use ringaug_recompose::Database;
use serde::Serialize;
use std::path::Path;

/// What an export wrote.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ValReport {
    /// Frames.
    pub frames: usize,
    /// Labels in the info file (shown by some view).
    pub instances: usize,
    /// Boxes in the ground truth (every movable label; `ringaug eval` filters by range, points
    /// and camera visibility).
    pub gt_boxes: usize,
}

/// Export every frame of `db` as split `split` into `out`, with the views of `cameras` (all the
/// database has when `None`): its info file, ground truth and rig hold those cameras only.
pub fn export_split(
    db: &Database,
    out: &Path,
    split: &str,
    opts: &ViewOptions,
    cameras: Option<&[CameraName]>,
    jobs: usize,
) -> Result<ValReport, ExportError> {
    if split.is_empty() || !split.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        return Err(ExportError::Invalid(format!("--split {split:?}: letters, digits, '_' and '-' only")));
    }
    let dir = out.join(format!("images/{split}"));
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| ExportError::Invalid(format!("thread pool: {e}")))?;
    let cams = rig_of(db, opts, cameras)?;
    let rig = rig_json(&cams);
    let seen = rig_visibility(&cams)?;
    let frames: Vec<(InfoSample, Vec<ResultBox>)> = pool.install(|| {
        (0..db.frames().len())
            .into_par_iter()
            .map(|i| export_frame(db, out, split, i, opts, cameras, &seen))
            .collect::<Result<Vec<_>, _>>()
    })?;
    let meta = MetaInfo::new(serde_json::json!({ "format": "ringaug-val-1", "split": split, "views": opts }));
    let report = ValReport {
        frames: frames.len(),
        instances: frames.iter().map(|(s, _)| s.instances.len()).sum(),
        gt_boxes: frames.iter().map(|(_, g)| g.len()).sum(),
    };
    let gt: Vec<(String, Vec<ResultBox>)> =
        frames.iter().map(|(s, g)| (token(&s.context_name, s.timestamp), g.clone())).collect();
    write_json(&out.join("gt_nuscenes.json"), &results_json(&gt))?;
    write_json(&out.join("rig.json"), &rig)?;
    let data_list = frames.into_iter().map(|(s, _)| s).collect();
    write_json(&out.join(format!("infos/{split}.json")), &InfoFile { metainfo: meta, data_list })?;
    Ok(report)
}

fn export_frame(
    db: &Database,
    out: &Path,
    split: &str,
    index: usize,
    opts: &ViewOptions,
    cameras: Option<&[CameraName]>,
    seen: &dyn Visibility,
) -> Result<(InfoSample, Vec<ResultBox>), ExportError> {
    let scene =
        db.load_scene_of(index, false, cameras).map_err(|source| ExportError::Frame { index, source })?;
    let (_, record) = db
        .frame_record(index)
        .ok_or_else(|| ExportError::Invalid(format!("database frame {index} has no record")))?;
    // One rule for the instances and the ground truth: a movable label of a scored class with
    // LiDAR points (or an unknown count) whose centre lies in some view's horizontal field of
    // view, as `ringaug eval --rig rig.json` decides it. A perfect detector of the instances
    // then scores exactly 1.
    // (The scene's labels are the record's movable ones, only its annotations in a sparsely
    // annotated segment: found by track id.)
    let points: Vec<Option<i64>> = scene
        .movable
        .iter()
        .map(|(_, _, id)| {
            record
                .labels
                .iter()
                .find(|l| &l.id == id && ObjectClass::parse(&l.class).is_some_and(ObjectClass::is_movable))
                .and_then(|l| l.num_lidar_points_in_box.map(i64::from))
        })
        .collect();
    let labels: Vec<(ObjectClass, Box3, bool)> =
        scene.movable.iter().map(|(c, b, _)| (*c, *b, false)).collect();
    let keep: Vec<bool> = labels
        .iter()
        .zip(points.iter().chain(std::iter::repeat(&None)))
        .map(|((c, b, _), n)| {
            scored_class(*c) && n.is_none_or(|n| n >= 1) && seen.sees(b.center.coords.to_array())
        })
        .collect();
    let stem = format!("images/{split}/{index:06}");
    let laid = lay_out_frame(&scene.cameras, &labels, Keep::Flagged(&keep), opts.size);
    let images = write_frame(out, &stem, &laid, opts)?;
    let cam_instances = laid
        .cam_instances()
        .ok_or_else(|| ExportError::Invalid(format!("database frame {index} has no camera")))?;
    let instances = laid.instances;
    let tok = token(&scene.segment, record.timestamp_micros);
    let gt = labels
        .iter()
        .zip(&points)
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(((c, b, _), n), _)| ResultBox::new(&tok, *c, b, -1.0, *n))
        .collect();
    let info = InfoSample {
        sample_idx: index as u64,
        context_name: scene.segment.clone(),
        timestamp: record.timestamp_micros,
        images,
        instances,
        cam_instances,
        ringaug: SampleMeta {
            epoch: None,
            index: index as u64,
            frame: scene.frame,
            empty: false,
            rig: [0.0; 6],
        },
        clip: None,
    };
    Ok((info, gt))
}

/// The classes NDS* scores (mmdet3d's Waymo set).
fn scored_class(class: ObjectClass) -> bool {
    matches!(class, ObjectClass::Vehicle | ObjectClass::Pedestrian | ObjectClass::Cyclist)
}

/// The rig of the first frame's written views, of the cameras of `cameras` (all when `None`)
/// (Waymo's calibrations differ by millimetres between vehicles; the azimuth rule is insensitive
/// to them).
fn rig_of(db: &Database, opts: &ViewOptions, cameras: Option<&[CameraName]>) -> Result<Rig, ExportError> {
    let rig = db.rig(0, cameras).map_err(|source| ExportError::Frame { index: 0, source })?;
    Ok(rig.map(|_, cam| ViewLayout::new(cam, opts.size).camera))
}
