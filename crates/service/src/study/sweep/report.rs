//! A sweep's report: one self-contained HTML file of inline SVG (no script, opens anywhere).
//!
//! - **Metric against parameter**: a scatter plot for every (metric, parameter) pair, one row
//!   of plots per metric; failed variants are left out.
//! - **Parallel coordinates**: every parameter and metric as a vertical axis (its own range),
//!   each done variant a polyline across them, coloured by the first metric (blue low, red
//!   high), so trade-offs and the parameters that drive a metric show at a glance.

use drivelab_io::study_file::Study;
use drivelab_io::table_file::{Cells, Table};

const W: f64 = 280.0;
const H: f64 = 190.0;
/// Room left of a plot for its axis labels (4 significant digits).
const PAD: f64 = 56.0;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn column<'a>(t: &'a Table, name: &str) -> Option<&'a [Option<f64>]> {
    t.columns.iter().find_map(|(n, c)| match c {
        Cells::Number(v) if n == name => Some(v.as_slice()),
        _ => None,
    })
}

fn range(v: &[f64]) -> (f64, f64) {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        (0.0, 1.0)
    } else if hi - lo <= 1e-12 * lo.abs().max(1.0) {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    }
}

fn fmt(x: f64) -> String {
    drivelab_report::round4(x)
}

/// Blue → red over `u` ∈ [0, 1].
fn colour(u: f64) -> String {
    let u = u.clamp(0.0, 1.0);
    format!(
        "rgb({},{},{})",
        (40.0 + 200.0 * u) as u8,
        (90.0 + 40.0 * (1.0 - (2.0 * u - 1.0).abs())) as u8,
        (230.0 - 190.0 * u) as u8
    )
}

fn scatter(xs: &[f64], ys: &[f64], xl: &str, yl: &str) -> String {
    let (x0, x1) = range(xs);
    let (y0, y1) = range(ys);
    let px = |x: f64| PAD + (x - x0) / (x1 - x0) * (W - PAD - 10.0);
    let py = |y: f64| H - PAD + 10.0 - (y - y0) / (y1 - y0) * (H - PAD - 10.0);
    let mut s = format!(
        "<svg width=\"{W}\" height=\"{}\" role=\"img\"><title>{} against {}</title>\
         <rect x=\"{PAD}\" y=\"10\" width=\"{}\" height=\"{}\" fill=\"#fafafa\" stroke=\"#bbb\"/>",
        H + 10.0,
        esc(yl),
        esc(xl),
        W - PAD - 10.0,
        H - PAD - 10.0
    );
    for (&x, &y) in xs.iter().zip(ys) {
        s += &format!(
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"#1f6fb4\" fill-opacity=\"0.7\"/>",
            px(x),
            py(y)
        );
    }
    s += &format!(
        "<text x=\"{PAD}\" y=\"{:.0}\" font-size=\"10\">{}</text>\
         <text x=\"{:.0}\" y=\"{:.0}\" font-size=\"10\" text-anchor=\"end\">{}</text>\
         <text x=\"{:.0}\" y=\"{:.0}\" font-size=\"11\" text-anchor=\"middle\">{}</text>\
         <text x=\"{:.0}\" y=\"14\" font-size=\"10\" text-anchor=\"end\">{}</text>\
         <text x=\"{:.0}\" y=\"{:.0}\" font-size=\"10\" text-anchor=\"end\">{}</text></svg>",
        H - PAD + 22.0,
        fmt(x0),
        W - 10.0,
        H - PAD + 22.0,
        fmt(x1),
        (PAD + W) / 2.0,
        H + 2.0,
        esc(xl),
        PAD - 3.0,
        fmt(y1),
        PAD - 3.0,
        H - PAD + 10.0,
        fmt(y0),
    );
    s
}

fn parallel(axes: &[(String, Vec<f64>)]) -> String {
    let n = axes.len();
    let rows = axes.first().map_or(0, |a| a.1.len());
    let width = (140.0 * n as f64).max(400.0);
    let (top, bottom) = (30.0, 300.0);
    let x = |k: usize| 60.0 + k as f64 * (width - 120.0) / (n.max(2) - 1) as f64;
    let ranges: Vec<(f64, f64)> = axes.iter().map(|(_, v)| range(v)).collect();
    let y = |k: usize, v: f64| {
        let (lo, hi) = ranges[k];
        bottom - (v - lo) / (hi - lo) * (bottom - top)
    };
    let colour_axis = axes
        .iter()
        .position(|(n, _)| n.starts_with('\u{0}'))
        .unwrap_or(n - 1);
    let mut s = format!(
        "<svg width=\"{width:.0}\" height=\"340\" role=\"img\"><title>parallel coordinates</title>"
    );
    for r in 0..rows {
        let pts: Vec<String> = (0..n)
            .map(|k| format!("{:.1},{:.1}", x(k), y(k, axes[k].1[r])))
            .collect();
        let (lo, hi) = ranges[colour_axis];
        let u = (axes[colour_axis].1[r] - lo) / (hi - lo);
        s += &format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-opacity=\"0.6\"/>",
            pts.join(" "),
            colour(u)
        );
    }
    for (k, (name, _)) in axes.iter().enumerate() {
        let (lo, hi) = ranges[k];
        s += &format!(
            "<line x1=\"{0:.1}\" y1=\"{top}\" x2=\"{0:.1}\" y2=\"{bottom}\" stroke=\"#333\"/>\
             <text x=\"{0:.1}\" y=\"{1}\" font-size=\"10\" text-anchor=\"middle\">{2}</text>\
             <text x=\"{0:.1}\" y=\"{3}\" font-size=\"10\" text-anchor=\"middle\">{4}</text>\
             <text x=\"{0:.1}\" y=\"332\" font-size=\"11\" text-anchor=\"middle\">{5}</text>",
            x(k),
            top - 6.0,
            fmt(hi),
            bottom + 14.0,
            fmt(lo),
            esc(name.trim_start_matches('\u{0}'))
        );
    }
    s + "</svg>"
}

/// The report of a sweep's table.
pub fn render(study: &Study, table: &Table, metrics: &[String]) -> String {
    let done: Vec<usize> = match table.columns.iter().find(|(n, _)| n == "status") {
        Some((_, Cells::Text(v))) => (0..v.len()).filter(|&r| v[r] == "done").collect(),
        _ => Vec::new(),
    };
    let params: Vec<String> = table
        .columns
        .iter()
        .skip(1)
        .take(study.parameters.len())
        .map(|(n, _)| n.clone())
        .collect();
    // Rows where the parameter and the metric both have a value.
    let pairs = |a: &[Option<f64>], b: &[Option<f64>]| -> (Vec<f64>, Vec<f64>) {
        done.iter()
            .filter_map(|&r| Some((a[r]?, b[r]?)))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .unzip()
    };
    let mut body = String::new();
    let plotted: Vec<&String> = metrics
        .iter()
        .filter(|m| column(table, m).is_some_and(|c| done.iter().any(|&r| c[r].is_some())))
        .collect();
    for m in &plotted {
        let mc = column(table, m).unwrap_or(&[]);
        body += &format!("<h3>{}</h3><div class=\"row\">", esc(m));
        for p in &params {
            let pc = column(table, p).unwrap_or(&[]);
            let (xs, ys) = pairs(pc, mc);
            body += &scatter(&xs, &ys, p, m);
        }
        body += "</div>";
    }
    // Parallel coordinates over the rows with every value present.
    let names: Vec<&String> = params.iter().chain(plotted.iter().copied()).collect();
    let cols: Vec<&[Option<f64>]> = names
        .iter()
        .map(|n| column(table, n).unwrap_or(&[]))
        .collect();
    let full: Vec<usize> = done
        .iter()
        .copied()
        .filter(|&r| {
            cols.iter()
                .all(|c| c.get(r).copied().flatten().is_some_and(f64::is_finite))
        })
        .collect();
    let mut axes: Vec<(String, Vec<f64>)> = names
        .iter()
        .zip(&cols)
        .map(|(n, c)| {
            (
                n.to_string(),
                full.iter().map(|&r| c[r].unwrap_or(0.0)).collect(),
            )
        })
        .collect();
    // Colour by the first metric (marked for `parallel`).
    if let Some(a) = axes.get_mut(params.len()) {
        a.0.insert(0, '\u{0}');
    }
    let par = if full.is_empty() || axes.len() < 2 {
        "<p>No variant has every value.</p>".to_string()
    } else {
        parallel(&axes)
    };
    format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>drivelab sweep {name}</title>\
         <style>body{{font-family:system-ui,sans-serif;margin:1.5em}}.row{{display:flex;flex-wrap:wrap;gap:8px}}\
         h3{{margin:1em 0 .3em}}</style></head><body>\
         <h1>Sweep {name}</h1><p>{n} variants, {d} done. Table: table.csv, table.parquet.</p>\
         <h2>Parallel coordinates</h2><p>Each line a variant, coloured by {first}.</p>{par}\
         <h2>Metric against parameter</h2>{body}</body></html>",
        name = esc(&study.name),
        n = table.rows(),
        d = done.len(),
        first = esc(plotted.first().map_or("—", |s| s.as_str())),
    )
}
