//! Fig. 7: the plan view at one scale and the depth over time.

use super::*;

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
    mesh(
        &mut chart,
        (Some("east [m]"), "north [m]"),
        (&et, &nt),
        &GRID,
    )?;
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
    let t_desc = if shift != 0.0 {
        "t − t₀ [s]"
    } else {
        "t [s]"
    };
    mesh(
        &mut chart,
        (Some(t_desc), "depth (down +) [m]"),
        (&tt, &zt),
        &GRID,
    )?;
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
