//! Stacked time panels (Fig. 8–10): each panel's y-axis from its measurement.

use super::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One panel of a time plot.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// y-axis label with unit.
    pub label: String,
    /// The measured values, one per sample.
    pub measured: &'a [f64],
    /// Model series with their legend labels (none, one or several).
    pub models: Vec<(String, &'a [f64])>,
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
        let x_desc = match (i + 1 == panels.len(), shift != 0.0) {
            (false, _) => None,
            (true, true) => Some("t − t₀ [s] (time since the first sample)"),
            (true, false) => Some("t [s]"),
        };
        // The time panels keep plotters' default grid lines at the ticks.
        let grid = Grid {
            bold: BLACK.mix(0.2),
            light: WHITE.mix(0.0),
        };
        mesh(&mut chart, (x_desc, p.label.as_str()), (&xt, &yt), &grid)?;
        chart
            .draw_series(LineSeries::new(
                t.iter().map(|v| v - shift).zip(p.measured.iter().copied()),
                BLACK.stroke_width(2),
            ))
            .map_err(|e| format!("{e:?}"))?;
        let mut clipped = vec![];
        for (k, (name, m)) in p.models.iter().enumerate() {
            let c = MODELS[k % MODELS.len()];
            chart
                .draw_series(LineSeries::new(
                    t.iter()
                        .map(|v| v - shift)
                        .zip(m.iter().map(|v| v.clamp(lo, hi))),
                    c.stroke_width(2),
                ))
                .map_err(|e| format!("{e:?}"))?;
            if m.iter().any(|v| !(lo..=hi).contains(v)) {
                clipped.push((name.as_str(), c));
            }
        }
        // A model that leaves the panel is drawn at its edge, and said so.
        let mut y = hi - 0.03 * (hi - lo);
        for (name, c) in clipped {
            let style = ("sans-serif", ticks::LABEL_PX)
                .into_font()
                .color(&c)
                .pos(Pos::new(HPos::Right, VPos::Top));
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{name}: beyond the axis, drawn at its edge"),
                    (t1 - 0.01 * (t1 - t0), y),
                    style,
                )))
                .map_err(|e| format!("{e:?}"))?;
            y -= 0.12 * (hi - lo);
        }
    }
    root.present().map_err(|e| format!("{e:?}"))
}

/// Writes `stem.png` and `stem.svg` of stacked time panels.
pub fn time_panels(stem: &Path, title: &str, t: &[f64], panels: &[Panel]) -> Result<Vec<PathBuf>> {
    png_and_svg!(stem, |root| draw_panels(root, title, t, panels, true))
}
