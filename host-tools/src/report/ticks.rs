//! Axis ticks a reader can use: nice numbers (1, 2 or 5 × 10ᵏ), as many as
//! fit the axis without their labels touching, printed with the decimals
//! the step needs and never as "-0"; decades with minor ticks on a log
//! axis. The figures draw exactly these (plotters' key points are
//! replaced), so the tests here check what a reader sees.

use plotters::style::{FontDesc, FontFamily, FontStyle};

/// Ticks of one axis: the values and their labels.
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    /// Tick positions, ascending, inside the axis range.
    pub values: Vec<f64>,
    /// One label per value.
    pub labels: Vec<String>,
}

/// Label font size, px (the figures use it for every tick label).
pub const LABEL_PX: f64 = 14.0;

/// Pixels between two neighbouring labels at least.
const GAP_PX: f64 = 12.0;

/// A label's rendered width and height in the figures' font, px.
pub fn label_size(text: &str) -> (f64, f64) {
    super::figures::init_font();
    let font = FontDesc::new(FontFamily::SansSerif, LABEL_PX, FontStyle::Normal);
    match font.box_size(text) {
        Ok((w, h)) => (w as f64, h as f64),
        // No font: a generous estimate.
        Err(_) => (0.62 * LABEL_PX * text.chars().count() as f64, LABEL_PX),
    }
}

/// The nice step (1, 2 or 5 × 10ᵏ) nearest above `raw`.
fn nice_step(raw: f64) -> f64 {
    let e = raw.log10().floor();
    let base = 10f64.powf(e);
    let f = raw / base;
    let m = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    m * base
}

/// Decimals that print every multiple of `step` distinctly.
fn decimals_for(step: f64) -> usize {
    (-(step.log10().floor()) as i64).clamp(0, 9) as usize
}

/// A tick label with `d` decimals, never "-0".
pub fn label(v: f64, d: usize) -> String {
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

/// Nice ticks over `lo..hi` for an axis `axis_px` long: the most ticks (at
/// most 10) whose labels fit side by side (`horizontal`: x axis, label
/// widths count; else y axis, label heights), at least two where the
/// range allows.
pub fn linear(lo: f64, hi: f64, axis_px: f64, horizontal: bool) -> Ticks {
    if !(hi > lo) || !lo.is_finite() || !hi.is_finite() {
        return Ticks {
            values: vec![],
            labels: vec![],
        };
    }
    let mut best = None;
    for target in (2..=10).rev() {
        let t = with_step(lo, hi, nice_step((hi - lo) / target as f64));
        if fits(&t, lo, hi, axis_px, horizontal) {
            best = Some(t);
            break;
        }
    }
    best.unwrap_or_else(|| {
        // Not even two fit: the ends' midpoint alone.
        let t = with_step(lo, hi, nice_step(hi - lo));
        if t.values.is_empty() {
            let v = 0.5 * (lo + hi);
            let step = nice_step((hi - lo) / 2.0);
            let v = (v / step).round() * step;
            Ticks {
                labels: vec![label(v, decimals_for(step))],
                values: vec![v],
            }
        } else {
            t
        }
    })
}

fn with_step(lo: f64, hi: f64, step: f64) -> Ticks {
    let d = decimals_for(step);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let values: Vec<f64> = (first..=last).map(|k| k as f64 * step).collect();
    let labels = values.iter().map(|v| label(*v, d)).collect();
    Ticks { values, labels }
}

/// Whether the labels, centred on their ticks along an axis `axis_px`
/// long over `lo..hi`, leave `GAP_PX` (12 px) between neighbours and stay
/// inside the axis (ends may overhang by half a label).
pub fn fits(t: &Ticks, lo: f64, hi: f64, axis_px: f64, horizontal: bool) -> bool {
    let px = |v: f64| (v - lo) / (hi - lo) * axis_px;
    let ext = |s: &str| {
        let (w, h) = label_size(s);
        if horizontal {
            w
        } else {
            h
        }
    };
    let mut prev_end = f64::NEG_INFINITY;
    for (v, l) in t.values.iter().zip(&t.labels) {
        let (c, e) = (px(*v), ext(l));
        let (a, b) = (c - e / 2.0, c + e / 2.0);
        if a < prev_end + GAP_PX {
            return false;
        }
        prev_end = b;
    }
    // Labels must also be distinct.
    let mut seen = std::collections::HashSet::new();
    t.labels.iter().all(|l| seen.insert(l.clone()))
}

/// A log axis over `lo..hi` (positive values) as drawn: log₁₀ of the
/// value on a linear axis, ticks at every decade labelled `10^k` as a
/// number, minor ticks at 2…9 × 10ᵏ (returned separately).
pub fn decades(lo: f64, hi: f64) -> (f64, f64, Ticks, Vec<f64>) {
    let (a, b) = (lo.max(1e-300).log10().floor(), hi.max(lo).log10().ceil());
    let b = if b <= a { a + 1.0 } else { b };
    let values: Vec<f64> = (a as i64..=b as i64).map(|k| k as f64).collect();
    let labels = values
        .iter()
        .map(|&k| {
            let v = 10f64.powf(k);
            if (-4.0..=5.0).contains(&k) {
                label(v, (-k).max(0.0) as usize)
            } else {
                format!("1e{k}")
            }
        })
        .collect();
    let minor = (a as i64..b as i64)
        .flat_map(|k| (2..10).map(move |m| k as f64 + (m as f64).log10()))
        .collect();
    (a, b, Ticks { values, labels }, minor)
}

/// The y-limits of a panel: the measurement's range with 5 % margins;
/// model values count only within half the measured span beyond it (a
/// diverging model is clipped at the limits, not scaled to).
pub fn data_limits(measured: &[f64], models: &[&[f64]]) -> (f64, f64) {
    let finite = |v: &&f64| v.is_finite();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in measured.iter().filter(finite) {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = (hi - lo).max(1e-9);
    let (clo, chi) = (lo - 0.5 * span, hi + 0.5 * span);
    for v in models.iter().flat_map(|m| m.iter()).filter(finite) {
        lo = lo.min(v.clamp(clo, chi));
        hi = hi.max(v.clamp(clo, chi));
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ranges that broke the old ticks: "-0.00", "400.00", overlapping or
    /// duplicate labels, a 600 s time axis, epoch-like offsets.
    const RANGES: [(f64, f64); 9] = [
        (0.0, 400.0),
        (-0.004, 0.003),
        (-0.52, 1.37),
        (0.0, 600.0),
        (12.3, 12.31),
        (-1500.0, 2500.0),
        (0.95, 1.05),
        (-3.2, -3.1),
        (0.0, 1e-5),
    ];

    #[test]
    fn labels_never_touch_and_are_distinct_on_either_axis() {
        for (lo, hi) in RANGES {
            for (px, horizontal) in [(860.0, true), (350.0, true), (140.0, false), (600.0, false)] {
                let t = linear(lo, hi, px, horizontal);
                assert!(
                    fits(&t, lo, hi, px, horizontal),
                    "{lo}..{hi} on {px} px: {t:?}"
                );
                assert!(t.values.len() >= 2, "{lo}..{hi} on {px} px: {t:?}");
                assert!(t.values.iter().all(|v| (lo..=hi).contains(v)));
                for l in &t.labels {
                    let negative_zero = l.starts_with('-') && l.parse::<f64>().unwrap() == 0.0;
                    assert!(!negative_zero, "{l}");
                }
            }
        }
    }

    #[test]
    fn ticks_are_nice_numbers_with_the_decimals_the_step_needs() {
        let t = linear(0.0, 400.0, 860.0, true);
        assert!(t.labels.iter().all(|l| !l.contains('.')), "{t:?}");
        let t = linear(-0.52, 1.37, 860.0, true);
        let steps: Vec<f64> = t.values.windows(2).map(|w| w[1] - w[0]).collect();
        let s = steps[0];
        assert!(steps.iter().all(|x| (x - s).abs() < 1e-12));
        let m = s / 10f64.powf(s.log10().floor());
        assert!(
            [1.0, 2.0, 5.0].iter().any(|n| (m - n).abs() < 1e-9),
            "step {s}"
        );
        assert!(t.labels.contains(&"0".to_string()), "{t:?}");
        // A tight range still prints distinct labels.
        let t = linear(12.3, 12.31, 860.0, true);
        assert!(t.labels.len() >= 2 && t.labels[0].len() > 4, "{t:?}");
    }

    #[test]
    fn a_log_axis_has_every_decade_and_minor_ticks() {
        let (a, b, t, minor) = decades(0.004, 0.9);
        assert_eq!((a, b), (-3.0, 0.0));
        assert_eq!(t.labels, ["0.001", "0.01", "0.1", "1"]);
        assert_eq!(minor.len(), 3 * 8);
        assert!(minor.iter().all(|m| *m > a && *m < b));
    }

    #[test]
    fn the_measurement_fills_the_panel_and_a_diverged_model_is_clipped() {
        let y: Vec<f64> = (0..100).map(|k| (k as f64 * 0.1).sin()).collect();
        let wild: Vec<f64> = (0..100).map(|k| k as f64 * 1e3).collect();
        let (lo, hi) = data_limits(&y, &[&wild]);
        // The measurement spans at least 60 % of the axis even with the
        // diverged model in the plot, and 90 % without it.
        assert!(2.0 / (hi - lo) >= 0.6, "{lo}..{hi}");
        let (lo, hi) = data_limits(&y, &[]);
        assert!(2.0 / (hi - lo) >= 0.9, "{lo}..{hi}");
    }
}
