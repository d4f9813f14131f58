//! `ringaug eval`: NDS* (mAP, mATE, mASE, mAOE) of predictions against ground truth, both in the
//! nuScenes detection results format with boxes in each sample's vehicle frame, computed exactly
//! as the nuScenes devkit computes its terms, overall and per distance band.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context as _;

/// Options of `ringaug eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Ground-truth results file (`{"meta":..., "results": {token: [box, ...]}}`).
    #[arg(long, value_name = "GT.json")]
    pub gt: PathBuf,

    /// Prediction results file; every sample in it must be in the ground truth.
    #[arg(long, value_name = "PRED.json")]
    pub pred: PathBuf,

    /// Class range in metres on the ego distance sqrt(x²+y²): one number for all classes, or
    /// `vehicle=75,pedestrian=50,cyclist=50`. Boxes at or beyond it are dropped.
    #[arg(long, value_name = "R", default_value = "75")]
    pub range: String,

    /// Drop GT whose known `num_pts` is below this (0 keeps all; GT without `num_pts` are kept).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub min_num_pts: i64,

    /// Camera rig: a Waymo segment (`.tfrecord`: the first frame's calibrations, GT whose centre
    /// projects into no camera image through the distortion model is not scored) or a JSON
    /// `{"cameras":[{"name":"FRONT","yaw_deg":0.2,"hfov_deg":50.3}, ...]}` (by azimuth only).
    #[arg(long, value_name = "RIG.json")]
    pub rig: Option<PathBuf>,

    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,

    /// Also write `metrics.json` and precision-recall / TP-error PNG plots into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Runs `ringaug eval`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let range = ringaug_eval::ClassRange::parse(&args.range)?;
    let visibility: Option<Arc<dyn ringaug_eval::Visibility>> = match &args.rig {
        Some(path) if path.extension().is_some_and(|e| e == "tfrecord") => {
            Some(Arc::new(WaymoRig::load(path)?))
        }
        Some(path) => Some(Arc::new(ringaug_eval::AzimuthFov::load(path)?)),
        None => None,
    };
    let cfg = ringaug_eval::EvalConfig {
        range,
        min_num_pts: (args.min_num_pts > 0).then_some(args.min_num_pts),
        visibility,
        keep_curves: args.out.is_some(),
        ..ringaug_eval::EvalConfig::default()
    };
    let (gt, pred) = ringaug_eval::load_gt_pred(&args.gt, &args.pred)?;
    let report = ringaug_eval::evaluate(&gt, &pred, &cfg)?;
    let mut text = if args.json { report.to_json() + "\n" } else { report.to_table() };
    if let Some(dir) = &args.out {
        let written = ringaug_eval::write_plots(&report, dir)
            .with_context(|| format!("writing plots to {}", dir.display()))?;
        if !args.json {
            for f in written {
                text.push_str(&format!("wrote {}\n", f.display()));
            }
        }
    }
    print_stdout(&text)
}

/// Visibility from a Waymo segment's camera calibrations: a point is seen when it projects, through
/// the camera's distortion model, inside the image of at least one camera.
struct WaymoRig(ringaug_core::Rig<ringaug_geometry::WaymoCameraModel>);

impl WaymoRig {
    fn load(path: &std::path::Path) -> anyhow::Result<Self> {
        let mut frames = ringaug_decode::FrameReader::open(path, ringaug_decode::ReaderOptions::default())?;
        let frame =
            frames.next().with_context(|| format!("{}: no frame to take the rig from", path.display()))??;
        let rig = ringaug_core::Rig::new(frame.cameras.values().map(|c| (c.name, c.model)).collect())
            .with_context(|| format!("{}: the first frame's camera calibrations", path.display()))?;
        Ok(Self(rig))
    }
}

impl ringaug_eval::Visibility for WaymoRig {
    fn sees(&self, [x, y, z]: [f64; 3]) -> bool {
        self.0.sees(ringaug_geometry::Point3::new(x, y, z))
    }
}

/// Prints without panicking when stdout is closed early (`ringaug eval ... | head`).
fn print_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(anyhow::Error::new(e).context("writing to stdout"))
        }
        _ => Ok(()),
    }
}
