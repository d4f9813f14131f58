//! `ringaug sample`: one recomposed ring sample, as JSON and pictures.

use crate::settings::Settings;
use anyhow::Context as _;
use image::{Rgb, RgbImage};
use ringaug_decode::encode::{PngLevel, depth_png, png_gray8, png_gray16, png_rgb, write_atomic};
use ringaug_recompose::{Clip, ClipKey, Database, Recomposer, Sample, SampleKey};
use ringaug_viz::canvas;
use ringaug_viz::montage::PANORAMA_ORDER;
use std::path::{Path, PathBuf};

/// Options of `ringaug sample`.
#[derive(clap::Args, Debug)]
pub struct SampleArgs {
    /// Database folder (from `ringaug build`).
    #[arg(long, value_name = "DB")]
    pub db: PathBuf,
    /// Sample index: frame i of the scene database.
    #[arg(long, required_unless_present = "clip", conflicts_with = "clip")]
    pub index: Option<u64>,
    /// A clip instead of a sample: clip C of the database's clips of `[recompose.clip]` (L
    /// consecutive frames of one segment recomposed together); with `--png`, each frame in
    /// `frame_K/` and the frames' montages one above the other in `clip.png`.
    #[arg(long, value_name = "C")]
    pub clip: Option<u64>,
    /// Frames per clip (default `[recompose.clip] len`).
    #[arg(long, value_name = "L", requires = "clip")]
    pub clip_len: Option<usize>,
    /// Epoch.
    #[arg(long, default_value_t = 0)]
    pub epoch: u64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// No rig perturbation (the rig block stays zero), whatever `[recompose.rig]` says.
    #[arg(long)]
    pub no_rig: bool,
    /// The sample's cameras, comma-separated (e.g. FRONT: the paper's Waymo-Mono setting);
    /// default `[recompose] cameras`, all five.
    #[arg(long, value_name = "NAMES")]
    pub cameras: Option<String>,
    /// Write per camera NAME.png, NAME_ids.png, NAME_depth.png, NAME_observed.png, plus
    /// montage.png and bev.png.
    #[arg(long, value_name = "DIR")]
    pub png: Option<PathBuf>,
    /// Print the sample's labels and statistics as JSON.
    #[arg(long)]
    pub json: bool,
    /// Re-render the moved rig on a GPU through wgpu (a `ringaug` built with `--features gpu`);
    /// without an adapter it says so and renders on the CPU.
    #[arg(long)]
    pub gpu: bool,
    /// Under a rig motion, re-render only the rows that views of this size ("HxW") read, as
    /// `ringaug epochs --size` and the Python `Augmenter` do: the other rows of a moved camera
    /// come out black and unobserved (with `--gpu` they are drawn, and the `max_unobserved`
    /// bound is still taken over the rows read). Default: every row.
    #[arg(long, value_name = "HxW")]
    pub rows_of: Option<String>,
}

/// Outline colours: inserted objects, original objects.
const INSERTED: Rgb<u8> = Rgb([255, 0, 200]);
const ORIGINAL: Rgb<u8> = Rgb([0, 220, 255]);

fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_atomic(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// The recomposer with a GPU attached when asked for and one is there; what it got, on stderr.
#[cfg(feature = "gpu")]
fn with_device(r: Recomposer, gpu: bool) -> Recomposer {
    if !gpu {
        return r;
    }
    match ringaug_recompose::gpu::GpuRewarp::new() {
        Ok(g) => {
            eprintln!("rig re-render on {}", g.adapter());
            r.with_gpu(std::sync::Arc::new(g))
        }
        Err(e) => {
            eprintln!("ringaug: {e}; the rig is re-rendered on the CPU");
            r
        }
    }
}

#[cfg(not(feature = "gpu"))]
fn with_device(r: Recomposer, gpu: bool) -> Recomposer {
    if gpu {
        eprintln!(
            "ringaug: built without the gpu feature (cargo build --release -p ringaug --features gpu); \
             the rig is re-rendered on the CPU"
        );
    }
    r
}

/// Run `ringaug sample`.
pub fn run(args: &SampleArgs, settings: &Settings) -> anyhow::Result<()> {
    let db = Database::open(&args.db)?;
    let mut cfg = crate::settings::with_cameras(&settings.recompose, args.cameras.as_deref())?;
    if args.no_rig {
        cfg.rig.enabled = false;
    }
    if let Some(len) = args.clip_len {
        cfg.clip.len = len;
    }
    let mut recomposer = Recomposer::new(db, cfg)?;
    if let Some(size) = &args.rows_of {
        let size: ringaug_export::Size = size.parse().with_context(|| format!("--rows-of {size}"))?;
        recomposer = recomposer.with_rendered_rows(ringaug_export::rows_read(size));
    }
    let recomposer = with_device(recomposer, args.gpu);
    let (Some(index), None) = (args.index, args.clip) else {
        return run_clip(args, &recomposer, args.clip.unwrap_or_default());
    };
    let key = SampleKey::new(args.seed, args.epoch, index);
    let sample = recomposer.sample(key).with_context(|| format!("sample {key:?}"))?;
    if let Some(dir) = &args.png {
        write_pngs(dir, &sample)?;
        eprintln!("sample images, montage.png and bev.png in {}", dir.display());
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&sample.to_json())?);
    }
    let s = &sample.stats;
    let r = &sample.motion;
    eprintln!(
        "{} frame {} ({}): {} objects, {} inserted of {} wanted ({} positions tried; rejected {:?}); rig pitch {:.2}° roll {:.2}° forward {:.2} m",
        sample.segment,
        sample.frame,
        if sample.empty { "empty" } else { "raw" },
        sample.objects.len(),
        s.placed,
        s.wanted,
        s.tried,
        s.rejected,
        r.pitch_deg,
        r.roll_deg,
        r.forward_m
    );
    Ok(())
}

/// `ringaug sample --clip C`.
fn run_clip(args: &SampleArgs, recomposer: &Recomposer, clip: u64) -> anyhow::Result<()> {
    let key = ClipKey::new(args.seed, args.epoch, clip);
    let c = recomposer.clip(key)?;
    if let Some(dir) = &args.png {
        let mut montages = Vec::with_capacity(c.frames.len());
        for (k, f) in c.frames.iter().enumerate() {
            montages.push(write_pngs(&dir.join(format!("frame_{k}")), &f.sample)?);
        }
        let path = dir.join("clip.png");
        ringaug_viz::write_png(&path, &stacked(&montages))
            .with_context(|| format!("writing {}", path.display()))?;
        eprintln!(
            "each frame's images in {}/frame_K, the frames' montages in {}",
            dir.display(),
            path.display()
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&clip_json(&c))?);
    }
    let s = &c.stats;
    let r = &c.motion;
    let moving = c.tracks.iter().filter(|t| t.moving()).count();
    eprintln!(
        "{} frames {}..={} ({}): {} inserted ({} moving) of {} wanted ({} positions tried; rejected {:?}); one rig for the clip: pitch {:.2}° roll {:.2}° forward {:.2} m",
        c.segment,
        c.frames.first().map_or(0, |f| f.sample.frame),
        c.frames.last().map_or(0, |f| f.sample.frame),
        if c.empty { "empty" } else { "raw" },
        s.placed,
        moving,
        s.wanted,
        s.tried,
        s.rejected,
        r.pitch_deg,
        r.roll_deg,
        r.forward_m
    );
    Ok(())
}

/// The `ringaug sample --clip --json` document (docs/formats.md).
fn clip_json(c: &Clip) -> serde_json::Value {
    let frames: Vec<serde_json::Value> = c
        .frames
        .iter()
        .map(|f| {
            serde_json::json!({
                "index": f.index,
                "timestamp_micros": f.timestamp_micros,
                "global_from_vehicle": f.global_from_vehicle.to_rows(),
                "ego2global": ringaug_export::epochs::ego2global(f, &c.motion),
                "sample": f.sample.to_json(),
            })
        })
        .collect();
    let tracks: Vec<serde_json::Value> = c
        .tracks
        .iter()
        .map(|t| {
            serde_json::json!({
                "track": t.track,
                "db_object": t.db_object,
                "class": t.class.as_str(),
                "box_global": t.box_global.to_waymo_array(),
                "velocity_global": t.velocity_global,
                "t_ref_micros": t.t_ref_micros,
            })
        })
        .collect();
    serde_json::json!({
        "key": c.key,
        "segment": c.segment,
        "empty": c.empty,
        "rig": c.motion,
        "stats": c.stats,
        "tracks": tracks,
        "frames": frames,
    })
}

/// Images one above the other, left-aligned.
fn stacked(images: &[RgbImage]) -> RgbImage {
    let width = images.iter().map(RgbImage::width).max().unwrap_or(1).max(1);
    let height = images.iter().map(RgbImage::height).sum::<u32>().max(1);
    let mut out = RgbImage::from_pixel(width, height, Rgb([20, 20, 20]));
    let mut y0 = 0;
    for img in images {
        image::imageops::replace(&mut out, img, 0, i64::from(y0));
        y0 += img.height();
    }
    out
}

/// Write a sample's pictures into `dir` (docs/formats.md); its montage, for a caller that
/// shows it again.
fn write_pngs(dir: &Path, sample: &Sample) -> anyhow::Result<RgbImage> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for c in &sample.cameras {
        let (w, h) = (c.cam.width_px, c.cam.height_px);
        let name = c.name.as_str();
        write(&dir.join(format!("{name}.png")), &png_rgb(w, h, &c.rgb, PngLevel::Default)?)?;
        write(&dir.join(format!("{name}_ids.png")), &png_gray16(w, h, &c.ids, PngLevel::Default)?)?;
        write(&dir.join(format!("{name}_depth.png")), &depth_png(w, h, &c.depth, PngLevel::Default)?)?;
        let observed: Vec<u8> = c.observed.iter().map(|o| if *o { 255 } else { 0 }).collect();
        write(&dir.join(format!("{name}_observed.png")), &png_gray8(w, h, &observed, PngLevel::Default)?)?;
    }
    let image = montage(sample);
    ringaug_viz::write_png(&dir.join("montage.png"), &image)
        .with_context(|| format!("writing {}", dir.join("montage.png").display()))?;
    if let Some(map) = &sample.freespace {
        ringaug_viz::write_png(&dir.join("bev.png"), &bev(sample, map))
            .with_context(|| format!("writing {}", dir.join("bev.png").display()))?;
    }
    Ok(image)
}

/// The five cameras side by side (panorama order) at half size, each object's silhouette
/// outlined: inserted in magenta, original in cyan; after rig perturbation the pixels no source
/// pixel explains (filled) are tinted blue.
fn montage(sample: &Sample) -> RgbImage {
    const S: u32 = 2;
    let cams: Vec<_> =
        PANORAMA_ORDER.iter().filter_map(|n| sample.cameras.iter().find(|c| c.name == *n)).collect();
    let width: u32 = cams.iter().map(|c| c.cam.width_px / S).sum();
    let height = cams.iter().map(|c| c.cam.height_px / S).max().unwrap_or(1);
    let mut img = RgbImage::from_pixel(width.max(1), height.max(1), Rgb([20, 20, 20]));
    let mut x0 = 0u32;
    for c in cams {
        let (w, h) = (c.cam.width_px as usize, c.cam.height_px as usize);
        let (pw, ph) = (w / S as usize, h / S as usize);
        let id_at = |x: usize, y: usize| c.ids[(y * S as usize) * w + x * S as usize];
        for y in 0..ph {
            for x in 0..pw {
                let mut acc = [0u32; 3];
                for dy in 0..S as usize {
                    for dx in 0..S as usize {
                        let i = (y * S as usize + dy) * w + x * S as usize + dx;
                        for (k, a) in acc.iter_mut().enumerate() {
                            *a += u32::from(c.rgb[i * 3 + k]);
                        }
                    }
                }
                let mut colour = Rgb(acc.map(|a| (a / (S * S)) as u8));
                if !c.observed[(y * S as usize) * w + x * S as usize] {
                    let [r, g, b] = colour.0;
                    colour = Rgb([r / 2, g / 2, b / 2 + 110]);
                }
                let id = id_at(x, y);
                let edge = id != 0
                    && [(x.wrapping_sub(1), y), (x + 1, y), (x, y.wrapping_sub(1)), (x, y + 1)]
                        .iter()
                        .any(|&(u, v)| u >= pw || v >= ph || id_at(u, v) != id);
                if edge {
                    let inserted = sample.objects.get(usize::from(id) - 1).is_some_and(|o| o.inserted);
                    colour = if inserted { INSERTED } else { ORIGINAL };
                }
                img.put_pixel(x0 + x as u32, y as u32, colour);
            }
        }
        canvas::label(&mut img, i64::from(x0) + 4, 4, c.name.as_str(), 2, Rgb([255, 255, 255]));
        x0 += pw as u32;
    }
    img
}

/// The freespace map with the original boxes (yellow) and the inserted ones (magenta).
fn bev(sample: &Sample, map: &ringaug_freespace::FreespaceMap) -> RgbImage {
    let px_per_cell = 3u32;
    let originals: Vec<_> = sample.objects.iter().filter(|o| !o.inserted).map(|o| o.box3).collect();
    let mut img = ringaug_freespace::render_png_scaled(map, &originals, px_per_cell);
    let half = map.grid().half_extent_m();
    let px_per_m = f64::from(px_per_cell) / map.cell_m();
    let to_px = |x: f64, y: f64| ((half - y) * px_per_m, (half - x) * px_per_m);
    for o in sample.objects.iter().filter(|o| o.inserted) {
        let c = o.box3.bev_corners();
        for k in 0..4 {
            let (p, q) = (c[k], c[(k + 1) % 4]);
            canvas::line(&mut img, to_px(p.x, p.y), to_px(q.x, q.y), 1, INSERTED);
        }
        let front = (c[0] + c[1]) / 2.0;
        let m = o.box3.center.coords.truncate();
        canvas::line(&mut img, to_px(m.x, m.y), to_px(front.x, front.y), 1, INSERTED);
    }
    img
}
