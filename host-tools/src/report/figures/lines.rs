//! Fig. 11 (the training cost on a log axis) and line charts of a few
//! series of points (Fig. 12, Fig. 13).

use super::*;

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
    mesh(
        &mut chart,
        (Some("iteration"), "J = ½·MSE (normalised), log scale"),
        (&xt, &yt),
        &Grid {
            bold: BLACK.mix(0.25),
            light: BLACK.mix(0.08),
        },
    )?;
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
    /// The label written under the x axis.
    pub x_desc: &'a str,
    /// The label written beside the y axis.
    pub y_desc: &'a str,
    /// The x-axis range, from and to.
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
    mesh(
        &mut chart,
        (Some(c.x_desc), c.y_desc),
        (&c.x_ticks, &yt),
        &GRID,
    )?;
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
