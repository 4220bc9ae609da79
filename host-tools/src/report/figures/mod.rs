//! Drawing the figures as PNG and SVG with `plotters` and an embedded
//! DejaVu Sans (no system fonts): what every figure shares (colours, the
//! atomic writer, our own axes and ticks, the legend strip) here; stacked
//! time panels (`panels`), the trajectory (`trajectory`), the
//! training curve and line charts (`lines`).

pub use lines::{line_chart, mse, LineChart};
pub use panels::{time_panels, Panel};
pub use trajectory::trajectory;

use super::ticks::{self, Ticks};
use crate::error::{err, Result};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

static FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

pub(crate) fn init_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

pub(super) const MODEL: RGBColor = RGBColor(0, 80, 220);
/// Colours of the model series, in order (blue, orange-red, green,
/// purple).
pub(super) const MODELS: [RGBColor; 4] = [
    MODEL,
    RGBColor(220, 70, 0),
    RGBColor(0, 150, 70),
    RGBColor(140, 40, 170),
];
pub(super) const SIZE: (u32, u32) = (1000, 750);
/// Colour of the stage boundaries in Fig. 11.
pub(super) const STAGE: RGBColor = RGBColor(220, 110, 0);

pub(super) fn err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> crate::error::Error + '_ {
    move |e| err!("cannot draw {}: {e:?}", path.display())
}

/// Draws into a temporary file beside `path` (same extension, so plotters
/// picks the same encoder) and renames it over `path`: a figure is either
/// the old one or the complete new one.
pub(super) fn atomic<F: FnOnce(&Path) -> Result<(), String>>(path: &Path, draw: F) -> Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(err!(
            "cannot write {}: directory {} does not exist",
            path.display(),
            dir.display()
        ));
    }
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("figure");
    let tmp = dir.join(format!(
        ".{}.{}.tmp.{}",
        name,
        std::process::id(),
        path.extension().and_then(|e| e.to_str()).unwrap_or("png")
    ));
    let result = draw(&tmp).map_err(err(path));
    if result.is_err() || !tmp.exists() {
        let _ = std::fs::remove_file(&tmp);
        return result.and(Err(err!("cannot write {}", path.display())));
    }
    // Through the shared writer: atomic, and never replacing a device,
    // FIFO or symlink at `path`.
    let bytes = std::fs::read(&tmp);
    let _ = std::fs::remove_file(&tmp);
    let bytes = bytes.map_err(|e| err!("cannot write {}: {e}", path.display()))?;
    Ok(crate::atomic::write_bytes(path, &bytes)?)
}

/// `path` with `.ext` added to its name (`m.v2_x` → `m.v2_x.png`, where
/// `with_extension` would make `m.png`).
pub(crate) fn with_extension_added(path: &Path, ext: &str) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".");
    name.push(ext);
    path.with_file_name(name)
}

/// Draws one figure twice, as `stem.png` and `stem.svg`, each written
/// atomically. (A macro because the drawing code is generic over the
/// backend, which a closure cannot be.)
macro_rules! png_and_svg {
    ($stem:expr, |$root:ident| $draw:expr) => {{
        init_font();
        let png = with_extension_added(&$stem, "png");
        let svg = with_extension_added(&$stem, "svg");
        atomic(&png, |p| {
            let $root = BitMapBackend::new(p, SIZE).into_drawing_area();
            $draw
        })?;
        atomic(&svg, |p| {
            let $root = SVGBackend::new(p, SIZE).into_drawing_area();
            $draw
        })?;
        Ok(vec![png, svg])
    }};
}

/// The range of the finite values with 5 % margins.
pub(super) fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = vals.collect();
    super::ticks::data_limits(&v, &[])
}

/// A linear axis over `lo..hi` whose key points are exactly our ticks
/// (major) and minor ticks (plotters' light points).
#[derive(Clone, Debug)]
pub(super) struct Axis {
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) major: Vec<f64>,
    pub(super) minor: Vec<f64>,
}

impl Axis {
    pub(super) fn new(lo: f64, hi: f64, t: &Ticks) -> Axis {
        Axis {
            lo,
            hi,
            major: t.values.clone(),
            minor: vec![],
        }
    }
}

impl Ranged for Axis {
    type ValueType = f64;
    type FormatOption = DefaultFormatting;
    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let f = (v - self.lo) / (self.hi - self.lo);
        limit.0 + (f * (limit.1 - limit.0) as f64).round() as i32
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.minor.clone()
        } else {
            self.major.clone()
        }
    }
}

/// The label of the tick nearest `v` (the formatter plotters calls for
/// each of our key points).
pub(super) fn label_of(t: &Ticks, v: f64) -> String {
    t.values
        .iter()
        .zip(&t.labels)
        .min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()))
        .map(|(_, l)| l.clone())
        .unwrap_or_default()
}

/// The time axis of `t`: the shift subtracted from every stamp (the first
/// stamp when it is an epoch time, else 0) and the shifted range.
pub(super) fn time_axis(t: &[f64]) -> (f64, f64, f64) {
    let first = t.first().copied().unwrap_or(0.0);
    let shift = if first.abs() > 1e5 { first } else { 0.0 };
    let t0 = first - shift;
    let t1 = (t.last().copied().unwrap_or(1.0) - shift).max(t0 + 1e-9);
    (shift, t0, t1)
}

/// How a chart's grid is drawn: the lines at the ticks, and at the minor
/// ticks (if any).
pub(super) struct Grid {
    pub(super) bold: RGBAColor,
    pub(super) light: RGBAColor,
}

/// The default grid: plotters' lines at the ticks, none at minor ticks.
pub(super) const GRID: Grid = Grid {
    bold: RGBAColor(0, 0, 0, 0.15),
    light: RGBAColor(255, 255, 255, 0.0),
};

/// Draws a chart's axes with our ticks: the tick labels from `xt` and
/// `yt`, the axis descriptions (none for `x_desc` `None`: a panel above
/// another), the grid.
pub(super) fn mesh<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<Axis, Axis>>,
    (x_desc, y_desc): (Option<&str>, &str),
    (xt, yt): (&Ticks, &Ticks),
    grid: &Grid,
) -> Result<(), String> {
    let xf = |v: &f64| label_of(xt, *v);
    let yf = |v: &f64| label_of(yt, *v);
    let mut m = chart.configure_mesh();
    m.y_desc(y_desc)
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .label_style(("sans-serif", ticks::LABEL_PX))
        .axis_desc_style(("sans-serif", 16))
        .bold_line_style(grid.bold)
        .light_line_style(grid.light);
    if let Some(d) = x_desc {
        m.x_desc(d);
    }
    m.draw().map_err(|e| format!("{e:?}"))
}

/// A legend in its own strip: a line sample and the name of each series.
pub(super) fn legend_strip<DB: DrawingBackend>(
    strip: &DrawingArea<DB, Shift>,
    names: &[(String, RGBColor)],
) -> Result<(), String> {
    let mut x = 90i32;
    for (name, c) in names {
        strip
            .draw(&PathElement::new(
                vec![(x, 14), (x + 24, 14)],
                c.stroke_width(3),
            ))
            .map_err(|e| format!("{e:?}"))?;
        strip
            .draw(&Text::new(name.clone(), (x + 30, 6), ("sans-serif", 15)))
            .map_err(|e| format!("{e:?}"))?;
        let (w, _) = ticks::label_size(name);
        x += 30 + (w * 15.0 / ticks::LABEL_PX) as i32 + 30;
    }
    Ok(())
}

/// The width of `area` less `less` px (label areas and margins).
pub(super) fn area_width<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, less: u32) -> f64 {
    area.dim_in_pixel().0.saturating_sub(less).max(1) as f64
}

/// The height of `area` less `less` px.
pub(super) fn area_height<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, less: u32) -> f64 {
    area.dim_in_pixel().1.saturating_sub(less).max(1) as f64
}

mod lines;
mod panels;
#[cfg(test)]
mod tests;
mod trajectory;
