//! The paper's figures (Fig. 7–11) as PNG and SVG with `plotters` and an
//! embedded DejaVu Sans (no system fonts): measured in black, model in blue.

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

fn init_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const MODEL: RGBColor = RGBColor(0, 80, 220);
/// Colours of the model series, in order (blue, orange-red, green).
const MODELS: [RGBColor; 3] = [MODEL, RGBColor(220, 70, 0), RGBColor(0, 150, 70)];
const SIZE: (u32, u32) = (1000, 750);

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

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// Decimals a tick label needs so that ticks about `span / 5` apart
/// print distinctly.
fn decimals(span: f64) -> usize {
    let step = (span / 5.0).abs();
    if !(step > 0.0) || !step.is_finite() {
        return 2;
    }
    (-(step.log10().floor()) as i64).clamp(0, 6) as usize
}

/// A tick label with `d` decimals, never "-0".
fn tick(v: f64, d: usize) -> String {
    let s = format!("{v:.d$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".into()
    } else {
        s
    }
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
        let mut x = 90i32;
        let names = std::iter::once(("measured".to_string(), BLACK)).chain(
            panels[0]
                .models
                .iter()
                .enumerate()
                .map(|(k, (n, _))| (n.clone(), MODELS[k % MODELS.len()])),
        );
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
            x += 50 + 9 * name.chars().count() as i32;
        }
    }
    let areas = body.split_evenly((panels.len(), 1));
    // Epoch time stamps read as time since the first sample.
    let (shift, t0, t1) = time_axis(t);
    let xd = decimals(t1 - t0);
    for (i, (area, p)) in areas.iter().zip(panels).enumerate() {
        // The y-limits follow the measurement; a model that runs off is
        // clipped at half a span beyond it instead of flattening the data.
        let (mlo, mhi) = range(p.measured.iter().copied());
        let span = mhi - mlo;
        let (lo, hi) = range(
            p.measured.iter().copied().chain(
                p.models
                    .iter()
                    .flat_map(|m| m.1.iter().copied())
                    .map(|v| v.clamp(mlo - 0.5 * span, mhi + 0.5 * span)),
            ),
        );
        let yd = decimals(hi - lo);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .margin_right(30)
            .x_label_area_size(if i + 1 == panels.len() { 40 } else { 20 })
            .y_label_area_size(80)
            .build_cartesian_2d(t0..t1, lo..hi)
            .map_err(|e| format!("{e:?}"))?;
        let mut mesh = chart.configure_mesh();
        let xf = move |v: &f64| tick(*v, xd);
        let yf = move |v: &f64| tick(*v, yd);
        mesh.y_desc(p.label.as_str())
            .x_label_formatter(&xf)
            .y_label_formatter(&yf)
            .label_style(("sans-serif", 14))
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
    t: &[f64],
    measured: &[[f64; 3]],
    models: &[(String, Vec<[f64; 3]>)],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| format!("{e:?}"))?;
    let root = root
        .titled(
            "Fig. 7 — trajectory: measured vs dead-reckoned from each model",
            ("sans-serif", 24),
        )
        .map_err(|e| format!("{e:?}"))?;
    let (plan, depth) = root.split_horizontally(SIZE.0 as i32 * 11 / 20);
    // Plan view, north up and east right at one scale, fitted to the
    // measured path (a model that wanders off is clipped at the edge).
    let (e0, e1) = range(measured.iter().map(|p| p[1]));
    let (n0, n1) = range(measured.iter().map(|p| p[0]));
    // One metre is as long east as north: the spans follow the plot
    // area's aspect (its size less the label areas and margins).
    let (w, h) = (
        (SIZE.0 * 11 / 20) as f64 - 60.0 - 30.0,
        SIZE.1 as f64 - 45.0 - 40.0 - 20.0,
    );
    let per_px = ((e1 - e0) / w).max((n1 - n0) / h) * 1.05;
    let (ec, nc) = (0.5 * (e0 + e1), 0.5 * (n0 + n1));
    let (se, sn) = (per_px * w, per_px * h);
    let (e0, e1, n0, n1) = (ec - se / 2.0, ec + se / 2.0, nc - sn / 2.0, nc + sn / 2.0);
    let d = decimals(se.min(sn));
    let mut chart = ChartBuilder::on(&plan)
        .margin(10)
        .margin_right(20)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(e0..e1, n0..n1)
        .map_err(|e| format!("{e:?}"))?;
    let f = move |v: &f64| tick(*v, d);
    chart
        .configure_mesh()
        .x_desc("east [m]")
        .y_desc("north [m]")
        .x_label_formatter(&f)
        .y_label_formatter(&f)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(|e| format!("{e:?}"))?;
    let clip = |p: &[f64; 3]| (p[1].clamp(e0, e1), p[0].clamp(n0, n1));
    chart
        .draw_series(LineSeries::new(
            measured.iter().map(clip),
            BLACK.stroke_width(2),
        ))
        .map_err(|e| format!("{e:?}"))?
        .label("measured")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    for (k, (name, model)) in models.iter().enumerate() {
        let c = MODELS[k % MODELS.len()];
        chart
            .draw_series(LineSeries::new(model.iter().map(clip), c.stroke_width(2)))
            .map_err(|e| format!("{e:?}"))?
            .label(format!("{name} (dead reckoning)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| format!("{e:?}"))?;
    // Depth over time, down positive (as the vehicle sees it).
    let (shift, t0, t1) = time_axis(t);
    let (z0, z1) = range(measured.iter().map(|p| p[2]));
    let zs = z1 - z0;
    let (z0, z1) = (z0 - 0.25 * zs, z1 + 0.25 * zs);
    let (td, zd) = (decimals(t1 - t0), decimals(z1 - z0));
    let mut chart = ChartBuilder::on(&depth)
        .margin(10)
        .margin_right(25)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, z1..z0)
        .map_err(|e| format!("{e:?}"))?;
    let tf = move |v: &f64| tick(*v, td);
    let zf = move |v: &f64| tick(*v, zd);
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
        .label_style(("sans-serif", 13))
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
    t: &[f64],
    measured: &[[f64; 3]],
    models: &[(String, Vec<[f64; 3]>)],
) -> Result<Vec<PathBuf>> {
    png_and_svg!(stem, |root| draw_trajectory(root, t, measured, models))
}

fn draw_mse<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    train: &[f64],
    val: &[f64],
    stages: &[usize],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| format!("{e:?}"))?;
    let n = train.len().max(val.len()).max(2) as f64;
    let lo = train
        .iter()
        .chain(val)
        .copied()
        .filter(|v| *v > 0.0)
        .fold(f64::INFINITY, f64::min)
        .min(1.0);
    let hi = train
        .iter()
        .chain(val)
        .copied()
        .fold(0.0f64, f64::max)
        .max(lo * 10.0);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Fig. 11 — mean-square error over BFGS iterations",
            ("sans-serif", 24),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(1.0..n, (lo * 0.8..hi * 1.2).log_scale())
        .map_err(|e| format!("{e:?}"))?;
    chart
        .configure_mesh()
        .x_desc("iteration")
        .y_desc("J = ½·MSE (normalised)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| {
            // Three significant digits, so no two ticks print alike.
            if *v >= 0.01 && *v < 1e4 {
                let d = (2 - v.log10().floor() as i32).max(0) as usize;
                format!("{v:.d$}")
            } else {
                format!("{v:.2e}")
            }
        })
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(|e| format!("{e:?}"))?;
    // Where each later stage of the schedule (a longer window, or the
    // state-space repair) begins: its cost is of another problem, so the
    // jump there is not a failure.
    for (k, &at) in stages.iter().enumerate() {
        let x = at as f64 + 1.0;
        let s = chart
            .draw_series(LineSeries::new(
                [(x, lo * 0.8), (x, hi * 1.2)],
                RGBColor(220, 110, 0).stroke_width(2),
            ))
            .map_err(|e| format!("{e:?}"))?;
        if k == 0 {
            s.label("stage boundary").legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 20, y)],
                    RGBColor(220, 110, 0).stroke_width(2),
                )
            });
        }
    }
    chart
        .draw_series(LineSeries::new(
            train.iter().enumerate().map(|(i, v)| (i as f64 + 1.0, *v)),
            BLACK.stroke_width(2),
        ))
        .map_err(|e| format!("{e:?}"))?
        .label("training")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            val.iter().enumerate().map(|(i, v)| (i as f64 + 1.0, *v)),
            MODEL.stroke_width(2),
        ))
        .map_err(|e| format!("{e:?}"))?
        .label("validation")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], MODEL.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| format!("{e:?}"))?;
    root.present().map_err(|e| format!("{e:?}"))
}

/// Fig. 11: `stem.png`/`.svg`, the stage boundaries (iteration indices) marked.
pub fn mse(stem: &Path, train: &[f64], val: &[f64], stages: &[usize]) -> Result<Vec<PathBuf>> {
    png_and_svg!(stem, |root| draw_mse(root, train, val, stages))
}
