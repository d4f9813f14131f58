//! PNG plots of the precision-recall and TP-error curves (no font or plotting dependency: a small
//! built-in 5×7 bitmap font and line drawing on an RGB buffer).

use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};

use crate::algo::{NELEM, recall_grid};
use crate::config::{DIST_THRESHOLDS_M, MIN_PRECISION, MIN_RECALL};
use crate::error::EvalError;
use crate::report::{ClassCurves, ClassResult, EvalReport};

const W: u32 = 720;
const H: u32 = 520;
const LEFT: i64 = 70;
const RIGHT: i64 = 24;
const TOP: i64 = 58;
const BOTTOM: i64 = 56;

const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
const BLACK: Rgb<u8> = Rgb([20, 20, 20]);
const GRID: Rgb<u8> = Rgb([225, 225, 225]);
const SHADE: Rgb<u8> = Rgb([242, 242, 242]);
const COLOURS: [Rgb<u8>; 4] =
    [Rgb([31, 119, 180]), Rgb([255, 127, 14]), Rgb([44, 160, 44]), Rgb([214, 39, 40])];

/// 5×7 glyphs, one byte per row, bit 4 = leftmost column.
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x11, 0x1F, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
        ',' => [0, 0, 0, 0, 0x0C, 0x04, 0x08],
        '-' => [0, 0, 0, 0x1F, 0, 0, 0],
        '+' => [0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0],
        '=' => [0, 0, 0x1F, 0, 0x1F, 0, 0],
        '@' => [0x0E, 0x11, 0x01, 0x0D, 0x15, 0x15, 0x0E],
        ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '/' => [0, 0x01, 0x02, 0x04, 0x08, 0x10, 0],
        '*' => [0, 0x04, 0x15, 0x0E, 0x15, 0x04, 0],
        _ => [0; 7],
    }
}

struct Canvas {
    img: RgbImage,
}

impl Canvas {
    fn new() -> Self {
        Self { img: RgbImage::from_pixel(W, H, WHITE) }
    }

    fn put(&mut self, x: i64, y: i64, c: Rgb<u8>) {
        if x >= 0 && y >= 0 && x < i64::from(W) && y < i64::from(H) {
            self.img.put_pixel(x as u32, y as u32, c);
        }
    }

    fn rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb<u8>) {
        for y in y0.min(y1)..=y0.max(y1) {
            for x in x0.min(x1)..=x0.max(x1) {
                self.put(x, y, c);
            }
        }
    }

    /// Line with a square pen of `thick` pixels.
    fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: Rgb<u8>, thick: i64) {
        let steps = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as i64).max(1);
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            let x = (x0 + (x1 - x0) * t).round() as i64;
            let y = (y0 + (y1 - y0) * t).round() as i64;
            let h = thick / 2;
            self.rect(x - h, y - h, x - h + thick - 1, y - h + thick - 1, c);
        }
    }

    /// Text in upper case, glyphs scaled by `s`; `(x, y)` is the top-left corner.
    fn text(&mut self, x: i64, y: i64, s: i64, text: &str, c: Rgb<u8>) {
        for (k, ch) in text.to_uppercase().chars().enumerate() {
            let g = glyph(ch);
            let ox = x + k as i64 * 6 * s;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        let px = ox + col * s;
                        let py = y + row as i64 * s;
                        self.rect(px, py, px + s - 1, py + s - 1, c);
                    }
                }
            }
        }
    }

    fn text_width(text: &str, s: i64) -> i64 {
        text.chars().count() as i64 * 6 * s
    }
}

/// Axes mapping data (x in [0, 1], y in [0, y_max]) to pixels.
struct Axes {
    y_max: f64,
}

impl Axes {
    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        let w = (i64::from(W) - LEFT - RIGHT) as f64;
        let h = (i64::from(H) - TOP - BOTTOM) as f64;
        (LEFT as f64 + x.clamp(0.0, 1.0) * w, TOP as f64 + h - (y / self.y_max).clamp(0.0, 1.0) * h)
    }

    fn frame(&self, cv: &mut Canvas, title: &str, y_label: &str, y_step: f64) {
        let (x0, y0) = self.px(0.0, 0.0);
        let (x1, y1) = self.px(1.0, self.y_max);
        // Grid.
        for i in 0..=10 {
            let (gx, _) = self.px(i as f64 / 10.0, 0.0);
            cv.line((gx, y0), (gx, y1), GRID, 1);
        }
        let n_y = (self.y_max / y_step).round() as i64;
        for i in 0..=n_y {
            let (_, gy) = self.px(0.0, i as f64 * y_step);
            cv.line((x0, gy), (x1, gy), GRID, 1);
            let label = format_tick(i as f64 * y_step);
            cv.text(x0 as i64 - 8 - Canvas::text_width(&label, 2), gy as i64 - 7, 2, &label, BLACK);
        }
        for i in 0..=5 {
            let v = i as f64 / 5.0;
            let (gx, _) = self.px(v, 0.0);
            let label = format_tick(v);
            cv.text(gx as i64 - Canvas::text_width(&label, 2) / 2, y0 as i64 + 8, 2, &label, BLACK);
        }
        // Box.
        cv.line((x0, y0), (x1, y0), BLACK, 2);
        cv.line((x0, y1), (x1, y1), BLACK, 2);
        cv.line((x0, y0), (x0, y1), BLACK, 2);
        cv.line((x1, y0), (x1, y1), BLACK, 2);
        cv.text(LEFT, 8, 2, title, BLACK);
        let xl = "RECALL";
        cv.text((x0 + x1) as i64 / 2 - Canvas::text_width(xl, 2) / 2, i64::from(H) - 24, 2, xl, BLACK);
        cv.text(8, TOP - 24, 2, y_label, BLACK);
    }

    fn curve(&self, cv: &mut Canvas, xs: &[f64], ys: &[f64], c: Rgb<u8>) {
        for k in 1..xs.len().min(ys.len()) {
            cv.line(self.px(xs[k - 1], ys[k - 1]), self.px(xs[k], ys[k]), c, 2);
        }
    }
}

fn format_tick(v: f64) -> String {
    let s = format!("{v:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() { "0".into() } else { s.into() }
}

fn legend(cv: &mut Canvas, entries: &[(String, Rgb<u8>)]) {
    let text_w = entries.iter().map(|(t, _)| Canvas::text_width(t, 2)).max().unwrap_or(0);
    let x = i64::from(W) - RIGHT - 50 - text_w;
    let mut y = TOP + 12;
    let box_h = entries.len() as i64 * 22 + 6;
    cv.rect(x - 10, y - 8, x + 40 + text_w, y - 8 + box_h, BLACK);
    cv.rect(x - 9, y - 7, x + 39 + text_w, y - 9 + box_h, WHITE);
    for (text, c) in entries {
        cv.rect(x, y + 5, x + 22, y + 8, *c);
        cv.text(x + 30, y, 2, text, BLACK);
        y += 22;
    }
}

fn pr_plot(c: &ClassResult, curves: &ClassCurves) -> RgbImage {
    let mut cv = Canvas::new();
    let ax = Axes { y_max: 1.0 };
    // Shade the parts AP ignores: recall <= min_recall, precision < min_precision.
    let (sx0, sy0) = ax.px(0.0, 0.0);
    let (sx1, sy1) = ax.px(MIN_RECALL, 1.0);
    cv.rect(sx0 as i64, sy1 as i64, sx1 as i64, sy0 as i64, SHADE);
    let (_, py) = ax.px(0.0, MIN_PRECISION);
    let (ex, _) = ax.px(1.0, 0.0);
    cv.rect(sx0 as i64, py as i64, ex as i64, sy0 as i64, SHADE);
    ax.frame(&mut cv, &format!("{} precision-recall  AP {:.4}", c.class.name(), c.ap), "PRECISION", 0.1);
    let grid = recall_grid();
    let mut entries = Vec::new();
    for (t, prec) in curves.precision.iter().enumerate() {
        let colour = COLOURS[t % COLOURS.len()];
        ax.curve(&mut cv, &grid, prec, colour);
        entries.push((format!("{} m  AP {:.4}", DIST_THRESHOLDS_M[t], c.ap_by_threshold[t]), colour));
    }
    legend(&mut cv, &entries);
    cv.img
}

fn tp_plot(c: &ClassResult, curves: &ClassCurves) -> RgbImage {
    let mut cv = Canvas::new();
    // Up to the maximum recall reached at 2 m: beyond it the devkit's curves are not used.
    let conf = &curves.confidence[crate::config::TP_THRESHOLD_INDEX];
    let last = conf.iter().rposition(|&v| v != 0.0).unwrap_or(0);
    let series = [
        (&curves.trans_err, format!("ATE {:.4} M", c.ate)),
        (&curves.scale_err, format!("ASE {:.4}", c.ase)),
        (&curves.orient_err, format!("AOE {:.4} RAD", c.aoe)),
    ];
    let peak =
        series.iter().flat_map(|(v, _)| v[..=last.min(NELEM - 1)].iter().copied()).fold(1.0f64, f64::max);
    let y_max = ((peak * 2.0).ceil() / 2.0).clamp(1.0, 4.0);
    let ax = Axes { y_max };
    let (sx0, sy0) = ax.px(0.0, 0.0);
    let (sx1, sy1) = ax.px(MIN_RECALL, y_max);
    cv.rect(sx0 as i64, sy1 as i64, sx1 as i64, sy0 as i64, SHADE);
    ax.frame(
        &mut cv,
        &format!("{} TP errors at 2 m (cumulative mean)", c.class.name()),
        "ERROR",
        if y_max > 2.0 { 0.5 } else { 0.1 * y_max.ceil() },
    );
    let grid = recall_grid();
    let mut entries = Vec::new();
    if last > 0 {
        for (k, (v, label)) in series.iter().enumerate() {
            let colour = COLOURS[k];
            ax.curve(&mut cv, &grid[..=last], &v[..=last], colour);
            entries.push((label.clone(), colour));
        }
    } else {
        entries.push(("NO RECALL ABOVE 0.1: ERRORS = 1".to_owned(), BLACK));
    }
    legend(&mut cv, &entries);
    cv.img
}

fn save(img: &RgbImage, path: &Path) -> Result<PathBuf, EvalError> {
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| EvalError::Write { file: path.to_path_buf(), message: e.to_string() })?;
    Ok(path.to_path_buf())
}

/// Writes `metrics.json` and, per class, `pr_<class>.png` (precision against recall at the four
/// thresholds) and `tp_<class>.png` (cumulative-mean TP errors at 2 m against recall) into `dir`,
/// creating it. Curves come from the overall evaluation; the report must have been made with
/// `keep_curves`. Returns the files written.
pub fn write_plots(report: &EvalReport, dir: impl AsRef<Path>) -> Result<Vec<PathBuf>, EvalError> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir)
        .map_err(|e| EvalError::Write { file: dir.to_path_buf(), message: e.to_string() })?;
    let mut written = Vec::new();
    let json_path = dir.join("metrics.json");
    std::fs::write(&json_path, report.to_json())
        .map_err(|e| EvalError::Write { file: json_path.clone(), message: e.to_string() })?;
    written.push(json_path);
    for c in &report.overall.classes {
        let Some(curves) = &c.curves else {
            continue;
        };
        written.push(save(&pr_plot(c, curves), &dir.join(format!("pr_{}.png", c.class.name())))?);
        written.push(save(&tp_plot(c, curves), &dir.join(format!("tp_{}.png", c.class.name())))?);
    }
    Ok(written)
}
