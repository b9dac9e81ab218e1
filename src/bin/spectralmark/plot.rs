//! The bench's plots: for one mesh and one attack family, the bit error rate (top panel) and
//! the detection score with the embedding key (bottom panel) of every method against the
//! attack level, as a self-contained SVG (no fonts or scripts needed to view it).
//!
//! Made to be read at a glance: each method has its own colour and marker; BER and score have
//! their own axes; series identical in a panel (the automatic preset is the paper preset on
//! meshes of the bench's size) are drawn once and named together in that panel's legend
//! ("spectral = auto"); levels are evenly spaced from the weakest to the strongest, labelled by
//! their numbers only, the words they share going into the axis title, so labels never overlap;
//! series are set 3 px apart sideways at each level, so equal values show every marker.

use std::fmt::Write as _;

/// One method's means over its seeds at each level of the family.
pub struct Series {
    pub name: String,
    pub ber: Vec<f64>,
    pub score: Vec<f64>,
}

/// The data of one plot.
pub struct Plot {
    pub mesh: String,
    pub family: String,
    /// The attack labels of the levels, weakest first (e.g. "noise 0.05 %").
    pub labels: Vec<String>,
    pub series: Vec<Series>,
}

const COLOURS: [&str; 8] = [
    "#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf",
];

const WIDTH: f64 = 720.0;
const LEFT: f64 = 62.0;
const PLOT_W: f64 = 420.0;
const LEGEND_X: f64 = LEFT + PLOT_W + 24.0;
const TITLE_H: f64 = 34.0;
const PANEL_H: f64 = 170.0;
const GAP: f64 = 26.0;
const BOTTOM: f64 = 52.0;

/// The plot as SVG text.
pub fn svg(p: &Plot) -> String {
    let height = TITLE_H + 2.0 * PANEL_H + GAP + BOTTOM;
    let (ticks, axis) = split_labels(&p.family, &p.labels);
    let n = p.labels.len();
    let px = |i: usize| {
        if n < 2 {
            LEFT + PLOT_W / 2.0
        } else {
            LEFT + 20.0 + i as f64 * (PLOT_W - 40.0) / (n - 1) as f64
        }
    };
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{WIDTH}\" height=\"{height}\" viewBox=\"0 0 {WIDTH} {height}\" font-family=\"DejaVu Sans, Arial, sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"15\" font-weight=\"bold\">{}: {}</text>",
        LEFT + PLOT_W / 2.0,
        esc(&p.mesh),
        esc(&p.family)
    );
    // Each axis from 0 to a tenth above its largest value (at least 0.5, BER's chance level),
    // so no marker sits on the frame.
    let top = |f: fn(&Series) -> &[f64]| {
        let max = p
            .series
            .iter()
            .flat_map(|s| f(s).iter().copied())
            .fold(0.47f64, f64::max);
        ((max + 0.03) * 10.0).ceil() / 10.0
    };
    let panels: [(&str, fn(&Series) -> &[f64]); 2] = [
        ("bit error rate (0.5: chance)", |s| &s.ber),
        ("detection score", |s| &s.score),
    ];
    for (k, (title, values)) in panels.iter().enumerate() {
        let top = top(*values);
        let y0 = TITLE_H + k as f64 * (PANEL_H + GAP);
        let py = |v: f64| y0 + PANEL_H - (v / top).clamp(0.0, 1.0) * PANEL_H;
        // Frame, grid and y ticks.
        let _ = writeln!(
            s,
            "<rect x=\"{LEFT}\" y=\"{y0}\" width=\"{PLOT_W}\" height=\"{PANEL_H}\" fill=\"none\" stroke=\"#444\"/>"
        );
        let steps = (top / 0.1).round() as usize;
        for j in 0..=steps {
            let v = j as f64 * 0.1;
            let y = py(v);
            if j > 0 && j < steps {
                let _ = writeln!(
                    s,
                    "<line x1=\"{LEFT}\" y1=\"{y:.1}\" x2=\"{}\" y2=\"{y:.1}\" stroke=\"#e4e4e4\"/>",
                    LEFT + PLOT_W
                );
            }
            let _ = writeln!(
                s,
                "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{v:.1}</text>",
                LEFT - 6.0,
                y + 4.0
            );
        }
        if k == 0 {
            // BER 0.5 is what a detector guessing at random reads.
            let _ = writeln!(
                s,
                "<line x1=\"{LEFT}\" y1=\"{0:.1}\" x2=\"{1}\" y2=\"{0:.1}\" stroke=\"#999\" stroke-dasharray=\"6 4\"/>",
                py(0.5),
                LEFT + PLOT_W
            );
        }
        for i in 0..n {
            let _ = writeln!(
                s,
                "<line x1=\"{0:.1}\" y1=\"{1}\" x2=\"{0:.1}\" y2=\"{2}\" stroke=\"#444\"/>",
                px(i),
                y0 + PANEL_H,
                y0 + PANEL_H + 4.0
            );
        }
        let _ = writeln!(
            s,
            "<text x=\"16\" y=\"{0}\" transform=\"rotate(-90 16 {0})\" text-anchor=\"middle\">{title}</text>",
            y0 + PANEL_H / 2.0
        );
        // Series, identical ones merged, and the panel's legend.
        let groups = merge(&p.series, *values);
        for (g, members) in groups.iter().enumerate() {
            // Series side by side at each level (3 px apart), so that equal values of
            // different series show every marker.
            let dodge = (g as f64 - (groups.len() - 1) as f64 / 2.0) * 3.0;
            let first = members[0];
            let col = COLOURS[first % COLOURS.len()];
            let vals = values(&p.series[first]);
            let pts: Vec<String> = vals
                .iter()
                .enumerate()
                .map(|(i, &v)| format!("{:.1},{:.1}", px(i) + dodge, py(v)))
                .collect();
            let _ = writeln!(
                s,
                "<polyline fill=\"none\" stroke=\"{col}\" stroke-width=\"2\" stroke-opacity=\"0.85\" points=\"{}\"/>",
                pts.join(" ")
            );
            for (i, &v) in vals.iter().enumerate() {
                s += &marker(first, px(i) + dodge, py(v), col);
            }
            let ly = y0 + 12.0 + 18.0 * g as f64;
            let _ = writeln!(
                s,
                "<line x1=\"{LEGEND_X}\" y1=\"{ly}\" x2=\"{}\" y2=\"{ly}\" stroke=\"{col}\" stroke-width=\"2\"/>",
                LEGEND_X + 26.0
            );
            s += &marker(first, LEGEND_X + 13.0, ly, col);
            let names: Vec<&str> = members.iter().map(|&m| p.series[m].name.as_str()).collect();
            let _ = writeln!(
                s,
                "<text x=\"{}\" y=\"{}\">{}</text>",
                LEGEND_X + 32.0,
                ly + 4.0,
                esc(&names.join(" = "))
            );
        }
    }
    // X tick labels and axis title under the lower panel.
    let yb = TITLE_H + 2.0 * PANEL_H + GAP;
    for (i, t) in ticks.iter().enumerate() {
        let _ = writeln!(
            s,
            "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            px(i),
            yb + 18.0,
            esc(t)
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{} (weakest to strongest)</text>",
        LEFT + PLOT_W / 2.0,
        yb + 40.0,
        esc(&axis)
    );
    s += "</svg>\n";
    s
}

/// Groups of series indices whose values in a panel are identical, in order of first member.
fn merge(series: &[Series], values: fn(&Series) -> &[f64]) -> Vec<Vec<usize>> {
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, sr) in series.iter().enumerate() {
        match groups.iter_mut().find(|g| {
            values(&series[g[0]])
                .iter()
                .zip(values(sr))
                .all(|(a, b)| a.to_bits() == b.to_bits())
        }) {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    groups
}

/// A marker shape per method index: circle, square, triangle, diamond, inverted triangle,
/// cross, plus, star-like x.
fn marker(k: usize, x: f64, y: f64, col: &str) -> String {
    let r = 4.5;
    match k % 8 {
        0 => format!("<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{r}\" fill=\"{col}\"/>\n"),
        1 => format!(
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{}\" height=\"{}\" fill=\"{col}\"/>\n",
            x - r,
            y - r,
            2.0 * r,
            2.0 * r
        ),
        2 => poly(&[(0.0, -1.3), (1.15, 0.75), (-1.15, 0.75)], x, y, r, col),
        3 => poly(
            &[(0.0, -1.35), (1.0, 0.0), (0.0, 1.35), (-1.0, 0.0)],
            x,
            y,
            r,
            col,
        ),
        4 => poly(&[(0.0, 1.3), (1.15, -0.75), (-1.15, -0.75)], x, y, r, col),
        5 => format!(
            "<path d=\"M{:.1},{:.1}L{:.1},{:.1}M{:.1},{:.1}L{:.1},{:.1}\" stroke=\"{col}\" stroke-width=\"2.5\"/>\n",
            x - r,
            y - r,
            x + r,
            y + r,
            x - r,
            y + r,
            x + r,
            y - r
        ),
        6 => format!(
            "<path d=\"M{:.1},{y:.1}L{:.1},{y:.1}M{x:.1},{:.1}L{x:.1},{:.1}\" stroke=\"{col}\" stroke-width=\"2.5\"/>\n",
            x - r - 1.0,
            x + r + 1.0,
            y - r - 1.0,
            y + r + 1.0
        ),
        _ => format!(
            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{r}\" fill=\"white\" stroke=\"{col}\" stroke-width=\"2\"/>\n"
        ),
    }
}

fn poly(pts: &[(f64, f64)], x: f64, y: f64, r: f64, col: &str) -> String {
    let p: Vec<String> = pts
        .iter()
        .map(|(a, b)| format!("{:.1},{:.1}", x + a * r, y + b * r))
        .collect();
    format!("<polygon points=\"{}\" fill=\"{col}\"/>\n", p.join(" "))
}

/// Tick labels and the axis title of a family's levels: the family's name and the words
/// every label shares at its start or end go into the title ("smoothing λ=0.1 [it]"), what
/// differs into the ticks ("5", "10", ...).
fn split_labels(family: &str, labels: &[String]) -> (Vec<String>, String) {
    let words: Vec<Vec<&str>> = labels
        .iter()
        .map(|l| {
            let l = l.strip_prefix(family).unwrap_or(l);
            l.split_whitespace().collect()
        })
        .collect();
    let shortest = words.iter().map(Vec::len).min().unwrap_or(0);
    let shared = |at: &dyn Fn(&Vec<&str>, usize) -> String, k: usize| {
        words.len() > 1 && words.iter().all(|w| at(w, k) == at(&words[0], k))
    };
    let front = |w: &Vec<&str>, k: usize| w[k].to_string();
    let back = |w: &Vec<&str>, k: usize| w[w.len() - 1 - k].to_string();
    let mut pre = 0;
    while pre < shortest && shared(&front, pre) {
        pre += 1;
    }
    let mut post = 0;
    while pre + post < shortest && shared(&back, post) {
        post += 1;
    }
    // Keep at least one word in each tick.
    if pre + post >= shortest && shortest > 0 {
        post = post.saturating_sub(1);
        if pre + post >= shortest {
            pre = shortest - 1;
        }
    }
    let ticks = words
        .iter()
        .map(|w| w[pre.min(w.len())..w.len().saturating_sub(post).max(pre.min(w.len()))].join(" "))
        .collect();
    let mut axis = family.to_string();
    if pre > 0 {
        axis = format!("{axis} {}", words[0][..pre].join(" "));
    }
    if post > 0 {
        let w = &words[0];
        axis = format!("{axis} [{}]", w[w.len() - post..].join(" "));
    }
    (ticks, axis)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
