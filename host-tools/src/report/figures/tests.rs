//! Image-level checks of the drawn figures.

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
    // The diverged model is marked where it is clipped, the others not.
    let marks: Vec<&str> = tx
        .iter()
        .filter(|t| t.4.contains("beyond the axis"))
        .map(|t| t.4.as_str())
        .collect();
    assert_eq!(marks, ["diverged: beyond the axis, drawn at its edge"]);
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
