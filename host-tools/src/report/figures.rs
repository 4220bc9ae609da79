//! The paper's figures (Fig. 7–11) as PNG and SVG with `plotters` and an
//! embedded DejaVu Sans (no system fonts): measured in black, model in blue.

use super::ticks::{self, Ticks};
use anyhow::{anyhow, Result};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

pub(crate) fn init_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const MODEL: RGBColor = RGBColor(0, 80, 220);
/// Colours of the model series, in order (blue, orange-red, green).
const MODELS: [RGBColor; 3] = [MODEL, RGBColor(220, 70, 0), RGBColor(0, 150, 70)];
const SIZE: (u32, u32) = (1000, 750);
/// Colour of the stage boundaries in Fig. 11.
const STAGE: RGBColor = RGBColor(220, 110, 0);

/// One panel of a time plot.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// y-axis label with unit.
    pub label: String,
    /// Measured series.
    pub measured: &'a [f64],
    /// Model series with their legend labels (none, one or several).
    pub models: Vec<(String, &'a [f64])>,
}

fn err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> anyhow::Error + '_ {
    move |e| anyhow!("cannot draw {}: {e:?}", path.display())
}

/// Draws into a temporary file beside `path` (same extension, so plotters
/// picks the same encoder) and renames it over `path`: a figure is either
/// the old one or the complete new one.
fn atomic<F: FnOnce(&Path) -> Result<(), String>>(path: &Path, draw: F) -> Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(anyhow!(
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
        return result.and(Err(anyhow!("cannot write {}", path.display())));
    }
    // Through the shared writer: atomic, and never replacing a device,
    // FIFO or symlink at `path`.
    let bytes = std::fs::read(&tmp);
    let _ = std::fs::remove_file(&tmp);
    let bytes = bytes.map_err(|e| anyhow!("cannot write {}: {e}", path.display()))?;
    Ok(crate::atomic::write_bytes(path, &bytes)?)
}

/// Draws one figure twice, as `stem.png` and `stem.svg`, each written
/// atomically. (A macro because the drawing code is generic over the
/// backend, which a closure cannot be.)
macro_rules! png_and_svg {
    ($stem:expr, |$root:ident| $draw:expr) => {{
        init_font();
        let png = $stem.with_extension("png");
        let svg = $stem.with_extension("svg");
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
fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = vals.collect();
    super::ticks::data_limits(&v, &[])
}

/// A linear axis over `lo..hi` whose key points are exactly our ticks
/// (major) and minor ticks (plotters' light points).
#[derive(Clone, Debug)]
struct Axis {
    lo: f64,
    hi: f64,
    major: Vec<f64>,
    minor: Vec<f64>,
}

impl Axis {
    fn new(lo: f64, hi: f64, t: &Ticks) -> Axis {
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
fn label_of(t: &Ticks, v: f64) -> String {
    t.values
        .iter()
        .zip(&t.labels)
        .min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()))
        .map(|(_, l)| l.clone())
        .unwrap_or_default()
}

/// The time axis of `t`: the shift subtracted from every stamp (the first
/// stamp when it is an epoch time, else 0) and the shifted range.
fn time_axis(t: &[f64]) -> (f64, f64, f64) {
    let first = t.first().copied().unwrap_or(0.0);
    let shift = if first.abs() > 1e5 { first } else { 0.0 };
    let t0 = first - shift;
    let t1 = (t.last().copied().unwrap_or(1.0) - shift).max(t0 + 1e-9);
    (shift, t0, t1)
}

/// A legend in its own strip: a line sample and the name of each series.
fn legend_strip<DB: DrawingBackend>(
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
fn area_width<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, less: u32) -> f64 {
    area.dim_in_pixel().0.saturating_sub(less).max(1) as f64
}

/// The height of `area` less `less` px.
fn area_height<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, less: u32) -> f64 {
    area.dim_in_pixel().1.saturating_sub(less).max(1) as f64
}

fn draw_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    t: &[f64],
    panels: &[Panel],
    legend: bool,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| format!("{e:?}"))?;
    let root = root
        .titled(title, ("sans-serif", 26))
        .map_err(|e| format!("{e:?}"))?;
    // The legend in its own strip above the panels, never over the data.
    let has_models = legend && panels.iter().any(|p| !p.models.is_empty());
    let (strip, body) = root.split_vertically(if has_models { 28 } else { 0 });
    if has_models {
        let names: Vec<(String, RGBColor)> = std::iter::once(("measured".to_string(), BLACK))
            .chain(
                panels[0]
                    .models
                    .iter()
                    .enumerate()
                    .map(|(k, (n, _))| (n.clone(), MODELS[k % MODELS.len()])),
            )
            .collect();
        legend_strip(&strip, &names)?;
    }
    let areas = body.split_evenly((panels.len(), 1));
    // Epoch time stamps read as time since the first sample.
    let (shift, t0, t1) = time_axis(t);
    let xt = ticks::linear(t0, t1, area_width(&body, 80 + 8 + 30), true);
    for (i, (area, p)) in areas.iter().zip(panels).enumerate() {
        // The y-limits follow the measurement; a model that runs off is
        // clipped at half a span beyond it instead of flattening the data.
        let models: Vec<&[f64]> = p.models.iter().map(|m| m.1).collect();
        let (lo, hi) = ticks::data_limits(p.measured, &models);
        let bottom = if i + 1 == panels.len() { 40 } else { 20 };
        let yt = ticks::linear(lo, hi, area_height(area, bottom + 16), false);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .margin_right(30)
            .x_label_area_size(bottom)
            .y_label_area_size(80)
            .build_cartesian_2d(Axis::new(t0, t1, &xt), Axis::new(lo, hi, &yt))
            .map_err(|e| format!("{e:?}"))?;
        let mut mesh = chart.configure_mesh();
        let xf = |v: &f64| label_of(&xt, *v);
        let yf = |v: &f64| label_of(&yt, *v);
        mesh.y_desc(p.label.as_str())
            .x_label_formatter(&xf)
            .y_label_formatter(&yf)
            .label_style(("sans-serif", ticks::LABEL_PX))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(WHITE.mix(0.0));
        if i + 1 == panels.len() {
            mesh.x_desc(if shift != 0.0 {
                "t − t₀ [s] (time since the first sample)"
            } else {
                "t [s]"
            });
        }
        mesh.draw().map_err(|e| format!("{e:?}"))?;
        chart
            .draw_series(LineSeries::new(
                t.iter().map(|v| v - shift).zip(p.measured.iter().copied()),
                BLACK.stroke_width(2),
            ))
            .map_err(|e| format!("{e:?}"))?;
        for (k, (_, m)) in p.models.iter().enumerate() {
            let c = MODELS[k % MODELS.len()];
            chart
                .draw_series(LineSeries::new(
                    t.iter()
                        .map(|v| v - shift)
                        .zip(m.iter().map(|v| v.clamp(lo, hi))),
                    c.stroke_width(2),
                ))
                .map_err(|e| format!("{e:?}"))?;
        }
    }
    root.present().map_err(|e| format!("{e:?}"))
}

/// Writes `stem.png` and `stem.svg` of stacked time panels.
pub fn time_panels(stem: &Path, title: &str, t: &[f64], panels: &[Panel]) -> Result<Vec<PathBuf>> {
    png_and_svg!(stem, |root| draw_panels(root, title, t, panels, true))
}

fn draw_trajectory<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    t: &[f64],
    measured: &[[f64; 3]],
    models: &[(String, Vec<[f64; 3]>)],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| format!("{e:?}"))?;
    let root = root
        .titled(title, ("sans-serif", 24))
        .map_err(|e| format!("{e:?}"))?;
    // The legend in a strip above both views, never over the data.
    let (strip, root) = root.split_vertically(28);
    let names: Vec<(String, RGBColor)> = std::iter::once(("measured".to_string(), BLACK))
        .chain(
            models
                .iter()
                .enumerate()
                .map(|(k, (n, _))| (format!("{n} (dead reckoning)"), MODELS[k % MODELS.len()])),
        )
        .collect();
    legend_strip(&strip, &names)?;
    let (plan, depth) = root.split_horizontally(SIZE.0 as i32 * 11 / 20);
    // Plan view, north up and east right at one scale, fitted to the
    // measured path (a model that wanders off is clipped at the edge).
    let (e0, e1) = range(measured.iter().map(|p| p[1]));
    let (n0, n1) = range(measured.iter().map(|p| p[0]));
    // One metre is as long east as north: the spans follow the plot
    // area's aspect (its size less the label areas and margins).
    let (w, h) = (
        (SIZE.0 * 11 / 20) as f64 - 60.0 - 30.0,
        SIZE.1 as f64 - 45.0 - 28.0 - 40.0 - 20.0,
    );
    let per_px = ((e1 - e0) / w).max((n1 - n0) / h) * 1.05;
    let (ec, nc) = (0.5 * (e0 + e1), 0.5 * (n0 + n1));
    let (se, sn) = (per_px * w, per_px * h);
    let (e0, e1, n0, n1) = (ec - se / 2.0, ec + se / 2.0, nc - sn / 2.0, nc + sn / 2.0);
    let (et, nt) = (
        ticks::linear(e0, e1, w, true),
        ticks::linear(n0, n1, h, false),
    );
    let mut chart = ChartBuilder::on(&plan)
        .margin(10)
        .margin_right(20)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(Axis::new(e0, e1, &et), Axis::new(n0, n1, &nt))
        .map_err(|e| format!("{e:?}"))?;
    let ef = |v: &f64| label_of(&et, *v);
    let nf = |v: &f64| label_of(&nt, *v);
    chart
        .configure_mesh()
        .x_desc("east [m]")
        .y_desc("north [m]")
        .x_label_formatter(&ef)
        .y_label_formatter(&nf)
        .label_style(("sans-serif", ticks::LABEL_PX))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(|e| format!("{e:?}"))?;
    let clip = |p: &[f64; 3]| (p[1].clamp(e0, e1), p[0].clamp(n0, n1));
    chart
        .draw_series(LineSeries::new(
            measured.iter().map(clip),
            BLACK.stroke_width(2),
        ))
        .map_err(|e| format!("{e:?}"))?;
    for (k, (_, model)) in models.iter().enumerate() {
        let c = MODELS[k % MODELS.len()];
        chart
            .draw_series(LineSeries::new(model.iter().map(clip), c.stroke_width(2)))
            .map_err(|e| format!("{e:?}"))?;
    }
    // Depth over time, down positive (as the vehicle sees it).
    let (shift, t0, t1) = time_axis(t);
    let (z0, z1) = range(measured.iter().map(|p| p[2]));
    let zs = z1 - z0;
    let (z0, z1) = (z0 - 0.25 * zs, z1 + 0.25 * zs);
    let tt = ticks::linear(t0, t1, area_width(&depth, 60 + 35), true);
    let zt = ticks::linear(z0, z1, area_height(&depth, 40 + 20), false);
    // Down positive: the axis runs from z1 at the bottom to z0 at the top.
    let mut chart = ChartBuilder::on(&depth)
        .margin(10)
        .margin_right(25)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(Axis::new(t0, t1, &tt), Axis::new(z1, z0, &zt))
        .map_err(|e| format!("{e:?}"))?;
    let tf = |v: &f64| label_of(&tt, *v);
    let zf = |v: &f64| label_of(&zt, *v);
    chart
        .configure_mesh()
        .x_desc(if shift != 0.0 {
            "t − t₀ [s]"
        } else {
            "t [s]"
        })
        .y_desc("depth (down +) [m]")
        .x_label_formatter(&tf)
        .y_label_formatter(&zf)
        .label_style(("sans-serif", ticks::LABEL_PX))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(|e| format!("{e:?}"))?;
    let series = |path: &[[f64; 3]]| -> Vec<(f64, f64)> {
        t.iter()
            .zip(path)
            .map(|(tk, p)| (tk - shift, p[2].clamp(z0, z1)))
            .collect()
    };
    chart
        .draw_series(LineSeries::new(series(measured), BLACK.stroke_width(2)))
        .map_err(|e| format!("{e:?}"))?;
    for (k, (_, model)) in models.iter().enumerate() {
        let c = MODELS[k % MODELS.len()];
        chart
            .draw_series(LineSeries::new(series(model), c.stroke_width(2)))
            .map_err(|e| format!("{e:?}"))?;
    }
    root.present().map_err(|e| format!("{e:?}"))
}

/// Fig. 7: `stem.png`/`.svg`, positions as NED `[x y z]`.
pub fn trajectory(
    stem: &Path,
    title: &str,
    t: &[f64],
    measured: &[[f64; 3]],
    models: &[(String, Vec<[f64; 3]>)],
) -> Result<Vec<PathBuf>> {
    png_and_svg!(stem, |root| draw_trajectory(
        root, title, t, measured, models
    ))
}

fn draw_mse<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    train: &[f64],
    val: &[f64],
    stages: &[usize],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| format!("{e:?}"))?;
    let root = root
        .titled(title, ("sans-serif", 24))
        .map_err(|e| format!("{e:?}"))?;
    // The legend in its own strip, never over the curves.
    let (strip, root) = root.split_vertically(28);
    let mut names = vec![
        ("training".to_string(), BLACK),
        ("validation".to_string(), MODEL),
    ];
    if !stages.is_empty() {
        names.push(("stage boundary (a new window length)".to_string(), STAGE));
    }
    legend_strip(&strip, &names)?;
    let n = train.len().max(val.len()).max(2) as f64;
    let pos = || {
        train
            .iter()
            .chain(val)
            .copied()
            .filter(|v| *v > 0.0 && v.is_finite())
    };
    let lo = pos().fold(f64::INFINITY, f64::min);
    let hi = pos().fold(0.0f64, f64::max);
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.1, 1.0) };
    // A log axis drawn as log₁₀ on a linear one: every decade labelled,
    // 2…9 × each decade as minor ticks.
    let (a, b, yt, minor) = ticks::decades(lo, hi);
    let xt = ticks::linear(1.0, n, area_width(&root, 90 + 30), true);
    let mut chart = ChartBuilder::on(&root)
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(
            Axis::new(1.0, n, &xt),
            Axis {
                minor,
                ..Axis::new(a, b, &yt)
            },
        )
        .map_err(|e| format!("{e:?}"))?;
    let xf = |v: &f64| label_of(&xt, *v);
    let yf = |v: &f64| label_of(&yt, *v);
    chart
        .configure_mesh()
        .x_desc("iteration")
        .y_desc("J = ½·MSE (normalised), log scale")
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .label_style(("sans-serif", ticks::LABEL_PX))
        .axis_desc_style(("sans-serif", 16))
        .bold_line_style(BLACK.mix(0.25))
        .light_line_style(BLACK.mix(0.08))
        .draw()
        .map_err(|e| format!("{e:?}"))?;
    let log = |v: f64| if v > 0.0 { v.log10().clamp(a, b) } else { a };
    // Where each later stage of the schedule (a longer window, or the
    // state-space repair) begins: its cost is of another problem, so the
    // jump there is not a failure.
    for (k, &at) in stages.iter().enumerate() {
        let x = at as f64 + 1.0;
        let s = chart
            .draw_series(LineSeries::new(
                [(x, a), (x, b)],
                RGBColor(220, 110, 0).stroke_width(2),
            ))
            .map_err(|e| format!("{e:?}"))?;
        if k == 0 {
            s.label("stage boundary (a new window length)")
                .legend(|(x, y)| {
                    PathElement::new(
                        vec![(x, y), (x + 20, y)],
                        RGBColor(220, 110, 0).stroke_width(2),
                    )
                });
        }
    }
    chart
        .draw_series(LineSeries::new(
            train
                .iter()
                .enumerate()
                .map(|(i, v)| (i as f64 + 1.0, log(*v))),
            BLACK.stroke_width(2),
        ))
        .map_err(|e| format!("{e:?}"))?;
    chart
        .draw_series(LineSeries::new(
            val.iter()
                .enumerate()
                .map(|(i, v)| (i as f64 + 1.0, log(*v))),
            MODEL.stroke_width(2),
        ))
        .map_err(|e| format!("{e:?}"))?;
    root.present().map_err(|e| format!("{e:?}"))
}

/// Fig. 11: `stem.png`/`.svg`, the stage boundaries (iteration indices) marked.
pub fn mse(
    stem: &Path,
    title: &str,
    train: &[f64],
    val: &[f64],
    stages: &[usize],
) -> Result<Vec<PathBuf>> {
    png_and_svg!(stem, |root| draw_mse(root, title, train, val, stages))
}

/// A line chart of a few series of points (each point marked), with
/// given x ticks (positions and labels) and the legend in a strip above
/// the plot, never over the data.
#[derive(Debug)]
pub struct LineChart<'a> {
    /// Title (with the file or data it is about).
    pub title: &'a str,
    /// x-axis description.
    pub x_desc: &'a str,
    /// y-axis description.
    pub y_desc: &'a str,
    /// x range.
    pub x: (f64, f64),
    /// x ticks (the caller's: e.g. horizons on a log axis).
    pub x_ticks: Ticks,
    /// y range (values beyond are drawn at the limit).
    pub y: (f64, f64),
    /// The series: legend label and points.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

fn draw_lines<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    c: &LineChart,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| format!("{e:?}"))?;
    let root = root
        .titled(c.title, ("sans-serif", 24))
        .map_err(|e| format!("{e:?}"))?;
    let (strip, body) = root.split_vertically(30);
    let names: Vec<(String, RGBColor)> = c
        .series
        .iter()
        .enumerate()
        .map(|(k, (n, _))| (n.clone(), MODELS[k % MODELS.len()]))
        .collect();
    legend_strip(&strip, &names)?;
    let (y0, y1) = c.y;
    let yt = ticks::linear(y0, y1, area_height(&body, 50 + 30), false);
    let mut chart = ChartBuilder::on(&body)
        .margin(15)
        .margin_right(40)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(Axis::new(c.x.0, c.x.1, &c.x_ticks), Axis::new(y0, y1, &yt))
        .map_err(|e| format!("{e:?}"))?;
    let xf = |v: &f64| label_of(&c.x_ticks, *v);
    let yf = |v: &f64| label_of(&yt, *v);
    chart
        .configure_mesh()
        .x_desc(c.x_desc)
        .y_desc(c.y_desc)
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .label_style(("sans-serif", ticks::LABEL_PX))
        .axis_desc_style(("sans-serif", 16))
        .bold_line_style(BLACK.mix(0.15))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| format!("{e:?}"))?;
    for (k, (_, pts)) in c.series.iter().enumerate() {
        let col = MODELS[k % MODELS.len()];
        let clipped: Vec<(f64, f64)> = pts
            .iter()
            .map(|&(x, y)| (x, if y.is_finite() { y.clamp(y0, y1) } else { y0 }))
            .collect();
        chart
            .draw_series(LineSeries::new(
                clipped.iter().copied(),
                col.stroke_width(2),
            ))
            .map_err(|e| format!("{e:?}"))?;
        chart
            .draw_series(clipped.iter().map(|&p| Circle::new(p, 5, col.filled())))
            .map_err(|e| format!("{e:?}"))?;
    }
    root.present().map_err(|e| format!("{e:?}"))
}

/// Writes `stem.png` and `stem.svg` of a [`LineChart`].
pub fn line_chart(stem: &Path, chart: &LineChart) -> Result<Vec<PathBuf>> {
    png_and_svg!(stem, |root| draw_lines(root, chart))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `<text>` elements of an SVG: x, y, anchor, font size, text.
    fn texts(svg: &str) -> Vec<(f64, f64, String, f64, String)> {
        let attr = |tag: &str, name: &str| -> Option<String> {
            let i = tag.find(&format!(" {name}=\""))? + name.len() + 3;
            Some(tag[i..].split('"').next()?.to_string())
        };
        svg.split("<text")
            .skip(1)
            .filter_map(|chunk| {
                let (tag, rest) = chunk.split_once('>')?;
                let text = rest.split("</text>").next()?.trim().to_string();
                Some((
                    attr(tag, "x")?.parse().ok()?,
                    attr(tag, "y")?.parse().ok()?,
                    attr(tag, "text-anchor").unwrap_or_default(),
                    attr(tag, "font-size")?.parse().ok()?,
                    text,
                ))
            })
            .collect()
    }

    #[test]
    fn drawn_tick_labels_never_overlap_and_the_measurement_fills_its_panel() {
        let d = tempfile::tempdir().unwrap();
        let t: Vec<f64> = (0..6001).map(|k| k as f64 * 0.1).collect();
        let small: Vec<f64> = t
            .iter()
            .map(|x| 0.0035 * (x * 0.05).sin() - 0.0005)
            .collect();
        let big: Vec<f64> = t.iter().map(|x| 200.0 + 200.0 * (x * 0.02).cos()).collect();
        let tight: Vec<f64> = t
            .iter()
            .map(|x| 12.3 + 0.01 * (x * 0.1).sin().abs())
            .collect();
        let wild: Vec<f64> = t.iter().map(|x| x * 1e3).collect();
        let panels = [
            Panel {
                label: "a".into(),
                measured: &small,
                models: vec![("diverged".into(), &wild)],
            },
            Panel {
                label: "b".into(),
                measured: &big,
                models: vec![],
            },
            Panel {
                label: "c".into(),
                measured: &tight,
                models: vec![],
            },
        ];
        let files = time_panels(&d.path().join("f"), "test", &t, &panels).unwrap();
        let svg = std::fs::read_to_string(&files[1]).unwrap();
        let tx = texts(&svg);
        // Tick labels: centred ones on a row (x axis), right-aligned ones in
        // a column (y axes). Their boxes, measured in the figure's font at
        // the drawn size, must not touch.
        let mut rows: std::collections::BTreeMap<i64, Vec<(f64, f64)>> = Default::default();
        let mut cols: std::collections::BTreeMap<i64, Vec<(f64, f64)>> = Default::default();
        for (x, y, anchor, fs, text) in &tx {
            let (w, h) = ticks::label_size(text);
            let k = fs / (ticks::LABEL_PX * 0.806);
            match anchor.as_str() {
                "middle" if text.parse::<f64>().is_ok() => rows
                    .entry(*y as i64)
                    .or_default()
                    .push((x - k * w / 2.0, x + k * w / 2.0)),
                "end" if text.parse::<f64>().is_ok() => {
                    cols.entry(*x as i64).or_default().push((*y, y + k * h))
                }
                _ => {}
            }
        }
        let mut checked = 0;
        for boxes in rows.values_mut().chain(cols.values_mut()) {
            boxes.sort_by(|a, b| a.0.total_cmp(&b.0));
            for w in boxes.windows(2) {
                assert!(
                    w[1].0 >= w[0].1,
                    "overlapping tick labels {:?} in {:?}",
                    w,
                    boxes
                );
            }
            checked += boxes.len();
        }
        assert!(checked >= 12, "found {checked} tick labels");
        // No label reads "-0".
        assert!(!rows.is_empty() && !cols.is_empty());
        assert!(!tx.iter().any(|t| t.4 == "-0" || t.4 == "-0.0"));
        // The measured series (black, 2 px) span most of their panels'
        // height, the diverged model notwithstanding.
        let mut spans = vec![];
        for chunk in svg.split("<polyline").skip(1) {
            if !(chunk.contains("stroke=\"#000000\"") && chunk.contains("stroke-width=\"2\"")) {
                continue;
            }
            let pts = chunk
                .split("points=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap();
            let ys: Vec<f64> = pts
                .split_whitespace()
                .filter_map(|p| p.split(',').nth(1)?.parse().ok())
                .collect();
            let (lo, hi) = ys
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
                    (a.min(*y), b.max(*y))
                });
            spans.push((lo, hi));
        }
        // A long series may be written as several polylines: merge the
        // overlapping ones into one per panel.
        spans.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut merged: Vec<(f64, f64)> = vec![];
        for (lo, hi) in spans {
            match merged.last_mut() {
                Some(m) if lo <= m.1 => m.1 = m.1.max(hi),
                _ => merged.push((lo, hi)),
            }
        }
        let spans: Vec<f64> = merged.iter().map(|m| m.1 - m.0).collect();
        assert_eq!(spans.len(), 3, "{spans:?}");
        // Each panel is about 200 px high with its labels: the data take
        // at least 120 px of it (a y-axis scaled to the diverged model
        // would leave the first one flat).
        assert!(spans.iter().all(|s| *s >= 120.0), "{spans:?}");
    }
}
