//! `spectralmark calibrate`: the measurements behind the verdict's false-alarm model
//! (`spectralmark::verdict`). For every mesh (the given ones and generated smooth, noisy and
//! CAD-like solids):
//! - unmarked: detect with `--keys` random keys (paper preset, raw reading), record the score
//!   (carrier patches that look embedded) and whether the read bits pass a c-bit check for
//!   c = 1..=8;
//! - marked with an owner's key (48 payload bits + 16 check bits): detect with that key, then
//!   with `--keys` other keys, and record the same.
//!
//! Writes samples.csv (one line per detection), summary.md (the beta-binomial fit, empirical
//! against modelled false-alarm rates with event counts, the acceptance counts) and two SVG
//! plots. `detect_many` shares one analysis per α level, so 1,000 keys cost 8 analyses.
//!
//! With `--method surface` (`run_surface`, into bench/calibration/surface): the surface
//! method's decoy score S (M = 64, raw reading) of the same meshes unmarked and of wrong keys
//! on them marked, the owner's S unattacked and after noise 0.5 % and smoothing 10, and the
//! measured against the modelled P(S ≥ s) (`verdict::decoy_tail`, `SURFACE_NULL_DF`).

use spectralmark::eval::attacks;
use spectralmark::verdict::{self, Verdict};
use spectralmark::{Mesh, Params};
use std::fmt::Write as _;

pub struct Options {
    pub meshes: Vec<String>,
    pub keys: usize,
    pub out: String,
    pub generated: bool,
    pub quiet: bool,
}

type Solid = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// A closed UV ellipsoid with semi-axes 2, 1.3, 1.
fn ellipsoid(rings: usize, segs: usize) -> Solid {
    let mut p = vec![[0.0, 0.0, 1.0]];
    for i in 1..rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
            p.push([
                2.0 * th.sin() * ph.cos(),
                1.3 * th.sin() * ph.sin(),
                th.cos(),
            ]);
        }
    }
    p.push([0.0, 0.0, -1.0]);
    let id = |i: usize, j: usize| (1 + (i - 1) * segs + j % segs) as u32;
    let mut t = Vec::new();
    for j in 0..segs {
        t.push([0, id(1, j), id(1, j + 1)]);
        t.push([(p.len() - 1) as u32, id(rings - 1, j + 1), id(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segs {
            t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (p, t)
}

/// A CAD-like solid: a 3 x 2 x 1 box, each face an n x n grid (edge vertices duplicated per
/// face; the library welds them), so most patches are flat.
fn block(n: usize) -> Solid {
    let size = [3.0, 2.0, 1.0];
    let mut p = Vec::new();
    let mut t = Vec::new();
    for axis in 0..3 {
        for side in [0.0f64, 1.0] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = p.len() as u32;
            for i in 0..=n {
                for j in 0..=n {
                    let mut q = [0.0; 3];
                    q[axis] = side * size[axis];
                    q[u] = size[u] * i as f64 / n as f64;
                    q[v] = size[v] * j as f64 / n as f64;
                    p.push(q);
                }
            }
            let id = |i: usize, j: usize| base + (i * (n + 1) + j) as u32;
            for i in 0..n {
                for j in 0..n {
                    let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                    // Outward winding: (u, v, axis) is right-handed, so the side at 1 keeps it.
                    if side > 0.5 {
                        t.push([a, b, c]);
                        t.push([a, c, d]);
                    } else {
                        t.push([a, c, b]);
                        t.push([a, d, c]);
                    }
                }
            }
        }
    }
    (p, t)
}

fn generated() -> Vec<(String, Solid)> {
    let smooth = ellipsoid(70, 140);
    let noisy = (attacks::noise(&smooth.0, 0.003, 17), smooth.1.clone());
    vec![
        ("gen-ellipsoid-smooth".into(), smooth),
        ("gen-ellipsoid-noisy".into(), noisy),
        ("gen-block-cad".into(), block(40)),
    ]
}

/// One detection of the calibration: what was read, before any verdict (the verdict is
/// recomputed from these with the library's current constants, see `--from-samples`).
struct Sample {
    mesh: String,
    /// "unmarked", "wrong-key" (marked with the owner's key, read with another) or "own-key".
    state: String,
    key: usize,
    /// Carrier patches whose ratio sits where embedding puts a 0, and a 1; the score model is
    /// about `verdict::score_count`, k1.
    k0: usize,
    k1: usize,
    /// The score count, `verdict::score_of_counts`.
    k: usize,
    bits: usize,
    /// Bit c-1: the read bits pass a c-bit check (last c bits = check value of the others).
    checks: u32,
    /// The read bits pass the 16-bit check.
    check16: bool,
    /// Own key only: the payload read equals the embedded one.
    payload_exact: bool,
}

impl Sample {
    fn p_score(&self) -> f64 {
        verdict::beta_binomial_tail(
            self.k,
            self.bits,
            verdict::UNMARKED_RATE,
            verdict::UNMARKED_OVERDISPERSION,
        )
    }
    fn found_raw(&self) -> bool {
        self.p_score() <= verdict::SCORE_GATE
    }
    fn found_check16(&self) -> bool {
        self.check16 && self.found_raw() && (self.state != "own-key" || self.payload_exact)
    }
}

fn passes(bits: &[bool], c: usize) -> bool {
    let m = bits.len();
    verdict::check_value(&bits[..m - c], c) == bits[m - c..]
}

fn sample(mesh: &str, state: &str, key: usize, d: &spectralmark::Detection) -> Sample {
    let p = Params::default();
    let (k0, k1) = p.method.counts(&d.ratios);
    let checks = (1..=8)
        .filter(|&c| passes(&d.bits, c))
        .fold(0u32, |a, c| a | 1 << (c - 1));
    Sample {
        mesh: mesh.to_string(),
        state: state.to_string(),
        key,
        k0,
        k1,
        k: verdict::score_of_counts((k0, k1)),
        bits: d.bits.len(),
        checks,
        check16: passes(&d.bits, 16),
        payload_exact: false,
    }
}

/// Reads a samples.csv written by `run` (to redo the summary and plots without measuring).
pub fn from_samples(path: &str, out: &str, keys: usize) -> Result<(), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut samples = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || format!("{path}:{}: malformed line", n + 1);
        if f.len() < 9 {
            return Err(bad());
        }
        let num = |i: usize| f[i].parse::<usize>().map_err(|_| bad());
        samples.push(Sample {
            mesh: f[0].to_string(),
            state: f[1].to_string(),
            key: num(2)?,
            k0: num(3)?,
            k1: num(4)?,
            k: verdict::score_of_counts((num(3)?, num(4)?)),
            bits: num(5)?,
            checks: u32::from_str_radix(&f[6].chars().rev().collect::<String>(), 2)
                .map_err(|_| bad())?,
            check16: f[7] == "1",
            payload_exact: f[8] == "1",
        });
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {out}: {e}"))?;
    write_csv(out, &samples)?;
    write_summary(out, &samples, &[], keys)
}

pub fn run(opts: &Options, load: &dyn Fn(&str) -> Result<Solid, String>) -> Result<(), String> {
    std::fs::create_dir_all(&opts.out).map_err(|e| format!("cannot create {}: {e}", opts.out))?;
    let mut solids: Vec<(String, Solid)> = Vec::new();
    for path in &opts.meshes {
        let name = std::path::Path::new(path)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(path)
            .to_string();
        solids.push((name, load(path)?));
    }
    if opts.generated {
        solids.extend(generated());
    }
    let keys: Vec<Vec<u8>> = (0..opts.keys)
        .map(|i| format!("calibration key {i}").into_bytes())
        .collect();
    let key_refs: Vec<&[u8]> = keys.iter().map(|k| k.as_slice()).collect();
    let owner = b"the owner's key";
    let mut samples = Vec::new();
    let mut notes = Vec::new();
    for (name, (p, t)) in &solids {
        let mesh = Mesh::new(p, t).map_err(|e| format!("{name}: {e}"))?;
        if !opts.quiet {
            eprintln!("calibrate: {name}: {} unmarked detections", keys.len());
        }
        // The paper's M = 64, or as many bits (a multiple of 8) as every α level can carry.
        let mut raw = Params::default();
        let ds = loop {
            match spectralmark::detect_many(&mesh, &key_refs, &raw) {
                Ok(ds) => break Some(ds),
                Err(spectralmark::Error::Capacity { available, .. }) if available >= 24 => {
                    raw.bits = available / 8 * 8;
                    notes.push(format!(
                        "{name}: M = {} (capacity {available} at some α)",
                        raw.bits
                    ));
                }
                Err(e) => {
                    notes.push(format!("{name}: unmarked detection refused: {e}"));
                    break None;
                }
            }
        };
        let Some(ds) = ds else { continue };
        for (i, d) in ds.iter().enumerate() {
            samples.push(sample(name, "unmarked", i, d));
        }
        let checked = Params {
            check_bits: 16,
            ..raw
        };
        if !opts.quiet {
            eprintln!(
                "calibrate: {name}: embedding with the owner's key, {} + 16 check bits",
                checked.payload_bits()
            );
        }
        let payload: Vec<bool> = (0..checked.payload_bits())
            .map(|i| (i * 37 + name.len()) % 5 < 2)
            .collect();
        let marked = match spectralmark::embed(&mesh, owner, &payload, &checked) {
            Ok(m) => m,
            Err(e) => {
                notes.push(format!("{name}: embedding refused: {e}"));
                continue;
            }
        };
        let mm = Mesh::new(&marked.positions, t).map_err(|e| e.to_string())?;
        let own = spectralmark::detect(&mm, owner, &checked).map_err(|e| e.to_string())?;
        let mut s = sample(name, "own-key", 0, &own);
        s.payload_exact = own.payload() == &payload[..];
        if own.verdict != Verdict::Found {
            notes.push(format!(
                "{name}: the owner's key is not found (score {:.3}, p_score {:.3e}, check {:?})",
                own.score, own.p_score, own.check
            ));
        }
        samples.push(s);
        if !opts.quiet {
            eprintln!("calibrate: {name}: {} wrong-key detections", keys.len());
        }
        let ds = spectralmark::detect_many(&mm, &key_refs, &raw).map_err(|e| e.to_string())?;
        for (i, d) in ds.iter().enumerate() {
            samples.push(sample(name, "wrong-key", i, d));
        }
    }
    write_csv(&opts.out, &samples)?;
    write_summary(&opts.out, &samples, &notes, opts.keys)?;
    if !opts.quiet {
        eprintln!(
            "calibrate: wrote {}/samples.csv, summary.md and plots",
            opts.out
        );
    }
    Ok(())
}

fn write_csv(dir: &str, samples: &[Sample]) -> Result<(), String> {
    let mut s = String::from(
        "mesh,state,key,k0,k1,bits,checks_c1_to_c8,check16,payload_exact,p_score,found_raw,found_check16\n",
    );
    for x in samples {
        let c: String = (0..8)
            .map(|i| if x.checks >> i & 1 == 1 { '1' } else { '0' })
            .collect();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{c},{},{},{:e},{},{}",
            x.mesh,
            x.state,
            x.key,
            x.k0,
            x.k1,
            x.bits,
            x.check16 as u8,
            x.payload_exact as u8,
            x.p_score(),
            x.found_raw() as u8,
            x.found_check16() as u8
        );
    }
    write_file(&format!("{dir}/samples.csv"), &s)
}

/// Maximum-likelihood beta-binomial fit of counts (k out of n, n may vary) on a grid: q
/// log-spaced in [1e-4, 0.5], ρ in [0, 0.95].
fn fit(samples: &[(usize, usize)]) -> (f64, f64) {
    let mut ns: Vec<usize> = samples.iter().map(|s| s.1).collect();
    ns.sort_unstable();
    ns.dedup();
    let mut best = (f64::NEG_INFINITY, 0.0, 0.0);
    for i in 0..=160 {
        let q = 1e-4 * (0.5f64 / 1e-4).powf(i as f64 / 160.0);
        for j in 0..=95 {
            let rho = j as f64 / 100.0;
            let pmfs: Vec<(usize, Vec<f64>)> = ns
                .iter()
                .map(|&n| (n, verdict::beta_binomial_ln_pmf(n, q, rho)))
                .collect();
            let ll: f64 = samples
                .iter()
                .map(|&(k, n)| pmfs.iter().find(|p| p.0 == n).expect("every n").1[k])
                .sum();
            if ll > best.0 {
                best = (ll, q, rho);
            }
        }
    }
    (best.1, best.2)
}

fn write_summary(
    dir: &str,
    samples: &[Sample],
    notes: &[String],
    keys: usize,
) -> Result<(), String> {
    let unmarked: Vec<&Sample> = samples.iter().filter(|s| s.state == "unmarked").collect();
    let wrong: Vec<&Sample> = samples.iter().filter(|s| s.state == "wrong-key").collect();
    let own: Vec<&Sample> = samples.iter().filter(|s| s.state == "own-key").collect();
    let n = unmarked.first().map_or(64, |s| s.bits);
    let ks: Vec<usize> = unmarked.iter().map(|s| s.k).collect();
    let (q, rho) = fit(&unmarked.iter().map(|s| (s.k, s.bits)).collect::<Vec<_>>());
    let mut s = format!(
        "# Calibration of the verdict\n\nWritten by `spectralmark calibrate` (paper preset, M = {n}, {keys} keys per mesh; α quantised to {} levels, so {keys} keys cost that many analyses per mesh).\n\n",
        8
    );
    s += "## Score of unmarked meshes\n\nScore k0 (`verdict::score_count`): carrier patches (of M) whose λ1/λ3 sits where embedding puts a 0 (within √T of 1); k1: near K, where embedding puts a 1 (for information: common on unmarked meshes, hence not the score).\n\n| mesh | M | detections | mean k0 (the score) | min k0 | max k0 | mean k1 |\n|---|---|---|---|---|---|---|\n";
    let mut meshes: Vec<&str> = Vec::new();
    for x in samples {
        if !meshes.contains(&x.mesh.as_str()) {
            meshes.push(&x.mesh);
        }
    }
    for m in &meshes {
        let v: Vec<usize> = unmarked
            .iter()
            .filter(|s| s.mesh == *m)
            .map(|s| s.k)
            .collect();
        if v.is_empty() {
            continue;
        }
        let k1 = unmarked
            .iter()
            .filter(|s| s.mesh == *m)
            .map(|s| s.k1)
            .sum::<usize>();
        let bits = unmarked.iter().find(|s| s.mesh == *m).map_or(0, |s| s.bits);
        let _ = writeln!(
            s,
            "| {m} | {bits} | {} | {:.2} | {} | {} | {:.2} |",
            v.len(),
            v.iter().sum::<usize>() as f64 / v.len() as f64,
            v.iter().min().unwrap(),
            v.iter().max().unwrap(),
            k1 as f64 / v.len() as f64
        );
    }
    let _ = write!(
        s,
        "\nBeta-binomial fit over all {} unmarked detections (maximum likelihood on a grid): q = {q:.5}, ρ = {rho:.2}. Library constants: q = {}, ρ = {}.\n\n",
        ks.len(),
        verdict::UNMARKED_RATE,
        verdict::UNMARKED_OVERDISPERSION
    );
    s += "## False-alarm rate of the score: P(k0 >= x) on unmarked meshes\n\n| x | events | empirical | model (library constants) | ratio model/empirical |\n|---|---|---|---|---|\n";
    let mut curve = Vec::new();
    for x in 0..=n {
        let events = ks.iter().filter(|&&k| k >= x).count();
        let emp = events as f64 / ks.len().max(1) as f64;
        // The samples' M may differ (small meshes): the model is the mixture of their tails.
        let model = unmarked
            .iter()
            .map(|s| {
                verdict::beta_binomial_tail(
                    x,
                    s.bits,
                    verdict::UNMARKED_RATE,
                    verdict::UNMARKED_OVERDISPERSION,
                )
            })
            .sum::<f64>()
            / unmarked.len().max(1) as f64;
        curve.push((x, events, emp, model));
        if events > 0 || model > 1e-12 {
            let _ = writeln!(
                s,
                "| {x} | {events} | {emp:.3e} | {model:.3e} | {} |",
                if events > 0 {
                    format!("{:.2}", model / emp)
                } else {
                    "-".into()
                }
            );
        }
    }
    let worst = curve
        .iter()
        .filter(|c| c.1 >= 100)
        .map(|c| (c.3 / c.2).max(c.2 / c.3))
        .fold(1.0f64, f64::max);
    let _ = write!(
        s,
        "\nWhere at least 100 events were measured, the model is within a factor {worst:.2} of the empirical rate.\n\n"
    );
    s += "## Check value: pass rate of a c-bit check on the bits a wrong reading returns\n\n| c | model 2^-c | unmarked: passes / detections | rate | wrong key on marked: passes / detections | rate |\n|---|---|---|---|---|---|\n";
    let mut checks = Vec::new();
    for c in 1..=8 {
        let pu = unmarked
            .iter()
            .filter(|x| x.checks >> (c - 1) & 1 == 1)
            .count();
        let pw = wrong
            .iter()
            .filter(|x| x.checks >> (c - 1) & 1 == 1)
            .count();
        let model = 0.5f64.powi(c);
        let ru = pu as f64 / unmarked.len().max(1) as f64;
        let rw = pw as f64 / wrong.len().max(1) as f64;
        checks.push((c, model, pu, ru, pw, rw));
        let _ = writeln!(
            s,
            "| {c} | {model:.3e} | {pu} / {} | {ru:.3e} | {pw} / {} | {rw:.3e} |",
            unmarked.len(),
            wrong.len()
        );
    }
    s += "\n## Acceptance counts\n\n| mesh | unmarked found (raw) | unmarked found (16-bit check) | own key found (16-bit check, payload exact) | wrong keys found (raw) | wrong keys found (16-bit check) | wrong keys: mean k0 |\n|---|---|---|---|---|---|---|\n";
    for m in &meshes {
        let u: Vec<&&Sample> = unmarked.iter().filter(|s| s.mesh == *m).collect();
        let w: Vec<&&Sample> = wrong.iter().filter(|s| s.mesh == *m).collect();
        let o = own.iter().find(|s| s.mesh == *m);
        let _ = writeln!(
            s,
            "| {m} | {} / {} | {} / {} | {} | {} / {} | {} / {} | {:.2} |",
            u.iter().filter(|s| s.found_raw()).count(),
            u.len(),
            u.iter().filter(|s| s.found_check16()).count(),
            u.len(),
            o.map_or("not embedded".into(), |o| (if o.found_check16() {
                "yes"
            } else {
                "NO"
            })
            .to_string()),
            w.iter().filter(|s| s.found_raw()).count(),
            w.len(),
            w.iter().filter(|s| s.found_check16()).count(),
            w.len(),
            w.iter().map(|s| s.k).sum::<usize>() as f64 / w.len().max(1) as f64
        );
    }
    for note in notes {
        let _ = writeln!(s, "\nNote: {note}");
    }
    s += "\nPlots: `plot-false-alarm.svg` (score), `plot-check.svg` (check value).\n";
    write_file(&format!("{dir}/summary.md"), &s)?;
    plot_score(dir, &curve, n)?;
    plot_check(dir, &checks)
}

const W: f64 = 520.0;
const H: f64 = 360.0;
const MARGIN: f64 = 60.0;

fn svg_frame(title: &str, xlabel: &str, ylabel: &str) -> String {
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{}\" y=\"20\" text-anchor=\"middle\">{title}</text>\n",
        W / 2.0
    );
    let _ = writeln!(
        svg,
        "<line x1=\"{MARGIN}\" y1=\"{0}\" x2=\"{1}\" y2=\"{0}\" stroke=\"black\"/><line x1=\"{MARGIN}\" y1=\"{MARGIN}\" x2=\"{MARGIN}\" y2=\"{0}\" stroke=\"black\"/>",
        H - MARGIN,
        W - MARGIN
    );
    let _ = writeln!(
        svg,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{xlabel}</text><text x=\"16\" y=\"{}\" transform=\"rotate(-90 16 {})\" text-anchor=\"middle\">{ylabel}</text>",
        W / 2.0,
        H - 20.0,
        H / 2.0,
        H / 2.0
    );
    svg
}

/// Log-scale y from 10^lo to 1.
fn log_axis(svg: &mut String, lo: i32) -> impl Fn(f64) -> f64 + use<> {
    let py = move |p: f64| {
        let l = p.max(10f64.powi(lo)).log10();
        H - MARGIN - (l - lo as f64) / (-lo as f64) * (H - 2.0 * MARGIN)
    };
    for e in lo..=0 {
        let y = py(10f64.powi(e));
        let _ = writeln!(
            svg,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">1e{e}</text><line x1=\"{MARGIN}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"#ddd\"/>",
            MARGIN - 5.0,
            y + 4.0,
            W - MARGIN
        );
    }
    py
}

fn polyline(
    svg: &mut String,
    pts: &[(f64, f64)],
    colour: &str,
    dash: bool,
    label: &str,
    row: usize,
) {
    let p: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
    let _ = writeln!(
        svg,
        "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\"{} points=\"{}\"/>",
        if dash {
            " stroke-dasharray=\"6 4\""
        } else {
            ""
        },
        p.join(" ")
    );
    let _ = writeln!(
        svg,
        "<text x=\"{}\" y=\"{}\" fill=\"{colour}\" text-anchor=\"end\">{label}</text>",
        W - MARGIN - 5.0,
        MARGIN + 14.0 + 14.0 * row as f64
    );
}

fn plot_score(dir: &str, curve: &[(usize, usize, f64, f64)], n: usize) -> Result<(), String> {
    let mut svg = svg_frame(
        "false-alarm rate of the score, unmarked meshes",
        "score k0 (carriers near 1, of M)",
        "P(k0 >= x)",
    );
    let lo = -12;
    let py = log_axis(&mut svg, lo);
    let px = |x: f64| MARGIN + x / n as f64 * (W - 2.0 * MARGIN);
    for x in (0..=n).step_by(8) {
        let _ = writeln!(
            svg,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{x}</text>",
            px(x as f64),
            H - MARGIN + 16.0
        );
    }
    let emp: Vec<(f64, f64)> = curve
        .iter()
        .filter(|c| c.1 > 0)
        .map(|c| (px(c.0 as f64), py(c.2)))
        .collect();
    let model: Vec<(f64, f64)> = curve.iter().map(|c| (px(c.0 as f64), py(c.3))).collect();
    polyline(&mut svg, &emp, "#d62728", false, "empirical", 0);
    polyline(&mut svg, &model, "#1f77b4", true, "beta-binomial model", 1);
    let gate = py(verdict::SCORE_GATE);
    let _ = writeln!(
        svg,
        "<line x1=\"{MARGIN}\" y1=\"{gate}\" x2=\"{}\" y2=\"{gate}\" stroke=\"#888\" stroke-dasharray=\"2 3\"/><text x=\"{}\" y=\"{}\" fill=\"#888\">score gate</text>",
        W - MARGIN,
        MARGIN + 4.0,
        gate - 4.0
    );
    svg += "</svg>\n";
    write_file(&format!("{dir}/plot-false-alarm.svg"), &svg)
}

fn plot_check(dir: &str, checks: &[(i32, f64, usize, f64, usize, f64)]) -> Result<(), String> {
    let mut svg = svg_frame(
        "check value: pass rate of wrong readings",
        "check bits c",
        "pass rate",
    );
    let py = log_axis(&mut svg, -4);
    let px = |c: f64| MARGIN + (c - 1.0) / 7.0 * (W - 2.0 * MARGIN);
    for c in 1..=8 {
        let _ = writeln!(
            svg,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{c}</text>",
            px(c as f64),
            H - MARGIN + 16.0
        );
    }
    let pick = |f: &dyn Fn(&(i32, f64, usize, f64, usize, f64)) -> f64| -> Vec<(f64, f64)> {
        checks.iter().map(|c| (px(c.0 as f64), py(f(c)))).collect()
    };
    polyline(&mut svg, &pick(&|c| c.1), "#1f77b4", true, "model 2^-c", 0);
    polyline(&mut svg, &pick(&|c| c.3), "#d62728", false, "unmarked", 1);
    polyline(
        &mut svg,
        &pick(&|c| c.5),
        "#2ca02c",
        false,
        "wrong key on marked",
        2,
    );
    svg += "</svg>\n";
    write_file(&format!("{dir}/plot-check.svg"), &svg)
}

/// Writes a result file atomically (`formats::atomic_write`): a failed or interrupted run
/// leaves the previous one whole.
fn write_file(path: &str, text: &str) -> Result<(), String> {
    spectralmark::formats::atomic_write_bytes(path, text.as_bytes())
        .map_err(|e| format!("cannot write {path}: {e}"))
}

/// One detection of the surface method's calibration (`run_surface`).
struct SurfaceSample {
    mesh: String,
    /// "unmarked", "wrong-key" (marked with the owner's key, read with another), "own-key",
    /// "own-noise-0.5%" or "own-smooth-10" (the owner's key after the attack).
    state: String,
    key: usize,
    bits: usize,
    wavelength: f64,
    /// The decoy score S = Σ z_j² (`Detection::score` × M).
    s: f64,
    /// The modelled P(S ≥ s) without this key's mark (`verdict::decoy_tail`).
    p: f64,
    found: bool,
}

fn surface_sample(
    mesh: &str,
    state: &str,
    key: usize,
    wavelength: f64,
    d: &spectralmark::Detection,
) -> SurfaceSample {
    let bits = d.bits.len();
    SurfaceSample {
        mesh: mesh.to_string(),
        state: state.to_string(),
        key,
        bits,
        wavelength,
        s: d.score * bits as f64,
        p: d.p_score,
        found: d.verdict == Verdict::Found,
    }
}

/// `spectralmark calibrate --method surface`: the surface method's decoy score (M = 64, raw
/// reading) on every mesh unmarked with `--keys` random keys, and marked with an owner's key
/// (48 payload + 16 check bits) then read with the owner's key (unattacked, after noise 0.5 %
/// and smoothing 10) and with the random keys. Writes samples.csv, summary.md (measured
/// against modelled P(S ≥ s), event counts, the factor-2 check) and plot-score.svg.
pub fn run_surface(
    opts: &Options,
    load: &dyn Fn(&str) -> Result<Solid, String>,
) -> Result<(), String> {
    use spectralmark::Method;
    std::fs::create_dir_all(&opts.out).map_err(|e| format!("cannot create {}: {e}", opts.out))?;
    let mut solids: Vec<(String, Solid)> = Vec::new();
    for path in &opts.meshes {
        let name = std::path::Path::new(path)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(path)
            .to_string();
        solids.push((name, load(path)?));
    }
    if opts.generated {
        solids.extend(generated());
    }
    let keys: Vec<Vec<u8>> = (0..opts.keys)
        .map(|i| format!("calibration key {i}").into_bytes())
        .collect();
    let key_refs: Vec<&[u8]> = keys.iter().map(|k| k.as_slice()).collect();
    let owner = b"the owner's key";
    let mut samples = Vec::new();
    let mut notes = Vec::new();
    for (name, (p, t)) in &solids {
        let mesh = Mesh::new(p, t).map_err(|e| format!("{name}: {e}"))?;
        let mut checked = Params {
            bits: 64,
            check_bits: 16,
            ..Params::for_method(Method::Surface)
        };
        let payload: Vec<bool> = (0..checked.payload_bits())
            .map(|i| (i * 37 + name.len()) % 5 < 2)
            .collect();
        if !opts.quiet {
            eprintln!("calibrate: {name}: embedding with the owner's key, 48 + 16 check bits");
        }
        // The default wavelength, or 0.03 where the mesh is too coarse for it (spot, cow):
        // the unmarked readings use the same, so that each mesh's null is the one its mark is
        // judged against.
        let marked = match spectralmark::embed(&mesh, owner, &payload, &checked) {
            Err(spectralmark::Error::InvalidParameter(e)) if e.contains("too coarse") => {
                checked.as_surface_mut().expect("surface").wavelength = 0.03;
                notes.push(format!(
                    "{name}: too coarse for the default wavelength ({e}); read and marked at wavelength 0.03"
                ));
                spectralmark::embed(&mesh, owner, &payload, &checked)
            }
            other => other,
        };
        let raw = Params {
            check_bits: 0,
            ..checked
        };
        let wavelength = raw.as_surface().expect("surface").wavelength;
        if !opts.quiet {
            eprintln!("calibrate: {name}: {} unmarked detections", keys.len());
        }
        let ds = spectralmark::detect_many(&mesh, &key_refs, &raw)
            .map_err(|e| format!("{name}: unmarked detection: {e}"))?;
        for (i, d) in ds.iter().enumerate() {
            samples.push(surface_sample(name, "unmarked", i, wavelength, d));
        }
        let marked = match marked {
            Ok(m) => m,
            Err(e) => {
                notes.push(format!("{name}: embedding refused: {e}"));
                continue;
            }
        };
        let read =
            |state: &str, pos: &[[f64; 3]], tris: &[[u32; 3]]| -> Result<SurfaceSample, String> {
                let m = Mesh::new(pos, tris).map_err(|e| e.to_string())?;
                let d = spectralmark::detect(&m, owner, &checked).map_err(|e| e.to_string())?;
                Ok(surface_sample(name, state, 0, wavelength, &d))
            };
        samples.push(read("own-key", &marked.positions, t)?);
        let noisy = attacks::Attack::Noise(0.005).apply(&marked.positions, t, 1);
        samples.push(read("own-noise-0.5%", &noisy.0, &noisy.1)?);
        let smooth = attacks::Attack::Smooth {
            lambda: attacks::SMOOTH_LAMBDA,
            iterations: 10,
        }
        .apply(&marked.positions, t, 1);
        samples.push(read("own-smooth-10", &smooth.0, &smooth.1)?);
        if !opts.quiet {
            eprintln!("calibrate: {name}: {} wrong-key detections", keys.len());
        }
        let mm = Mesh::new(&marked.positions, t).map_err(|e| e.to_string())?;
        let ds = spectralmark::detect_many(&mm, &key_refs, &raw).map_err(|e| e.to_string())?;
        for (i, d) in ds.iter().enumerate() {
            samples.push(surface_sample(name, "wrong-key", i, wavelength, d));
        }
    }
    write_surface_csv(&opts.out, &samples)?;
    write_surface_summary(&opts.out, &samples, &notes, opts.keys)?;
    if !opts.quiet {
        eprintln!(
            "calibrate: wrote {}/samples.csv, summary.md and plot-score.svg",
            opts.out
        );
    }
    Ok(())
}

/// Mean, standard deviation and maximum.
fn stats(v: &[f64]) -> (f64, f64, f64) {
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (
        mean,
        var.sqrt(),
        v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    )
}

fn write_surface_summary(
    dir: &str,
    samples: &[SurfaceSample],
    notes: &[String],
    keys: usize,
) -> Result<(), String> {
    let null: Vec<&SurfaceSample> = samples
        .iter()
        .filter(|s| s.state == "unmarked" || s.state == "wrong-key")
        .collect();
    let m = null.first().map_or(64, |s| s.bits);
    let d = spectralmark::methods::surface::DECOYS;
    let nu = verdict::SURFACE_NULL_DF;
    let df = d as f64;
    let (mean_f, var_f) = (
        df / (df - 2.0),
        2.0 * df * df * (df - 1.0) / ((df - 2.0).powi(2) * (df - 4.0)),
    );
    let mut s = format!(
        "# Calibration of the surface method's score\n\nWritten by `spectralmark calibrate --method surface` (M = {m} regions, raw reading, {keys} keys per mesh, D = {d} decoys).\n\nThe score S = Σ_j z_j², z_j = C_j / √(mean_d C_{{j,d}}²): each region's correlation with the key's pattern over its correlations with {d} public decoy patterns. Without this key's mark each z_j² is F(1, {d}), so S is a sum of M of them: mean {:.1}, standard deviation {:.1} (`verdict::decoy_tail` computes its tail exactly on a lattice). The report's `score` is S / M.\n\n",
        m as f64 * mean_f,
        (m as f64 * var_f).sqrt()
    );
    let mut meshes: Vec<&str> = Vec::new();
    for x in samples {
        if !meshes.contains(&x.mesh.as_str()) {
            meshes.push(&x.mesh);
        }
    }
    s += "## S per mesh\n\n| mesh | wavelength | unmarked: mean / sd / max | wrong keys on marked: mean / sd / max | own key | own key, noise 0.5 % | own key, smoothing 10 |\n|---|---|---|---|---|---|---|\n";
    let own = |m: &str, state: &str| {
        samples
            .iter()
            .find(|x| x.mesh == m && x.state == state)
            .map_or("-".to_string(), |x| {
                format!(
                    "{:.0} (p {:.1e}, {})",
                    x.s,
                    x.p,
                    if x.found { "found" } else { "NOT found" }
                )
            })
    };
    for mesh in &meshes {
        let of = |state: &str| -> String {
            let v: Vec<f64> = samples
                .iter()
                .filter(|x| x.mesh == *mesh && x.state == state)
                .map(|x| x.s)
                .collect();
            if v.is_empty() {
                return "-".into();
            }
            let (a, b, c) = stats(&v);
            format!("{a:.1} / {b:.1} / {c:.0}")
        };
        let wl = samples
            .iter()
            .find(|x| x.mesh == *mesh)
            .map_or(0.0, |x| x.wavelength);
        let _ = writeln!(
            s,
            "| {mesh} | {wl} | {} | {} | {} | {} | {} |",
            of("unmarked"),
            of("wrong-key"),
            own(mesh, "own-key"),
            own(mesh, "own-noise-0.5%"),
            own(mesh, "own-smooth-10")
        );
    }
    s += "\nOwn key: read with its 16 check bits (found = the check matches); p is the modelled P(S ≥ s) without the mark (at most P(S ≥ end of the lattice) beyond it, about 1e-13).\n\n";
    let _ = write!(
        s,
        "## P(S ≥ s) without this key's mark: measured against modelled\n\nAll unmarked and wrong-key readings pooled. The library's model is a sum of M F(1, ν), ν = `verdict::SURFACE_NULL_DF` = {nu} (fitted below: the measured tail is heavier than 16 decoys and Gaussian correlations give); the column F(1, {d}) is that theory.\n\n| s | events | measured | model ν = {nu} | model / measured | F(1, {d}) / measured |\n|---|---|---|---|---|---|\n"
    );
    let n = null.len().max(1) as f64;
    let mut curve = Vec::new();
    let mut x = 40.0;
    while x <= 240.0 {
        let events = null.iter().filter(|v| v.s >= x).count();
        let measured = events as f64 / n;
        let model = verdict::decoy_tail(x, m, nu);
        let theory = verdict::decoy_tail(x, m, d);
        curve.push((x, events, measured, model));
        let ratio = |a: f64| {
            if events > 0 {
                format!("{:.2}", a / measured)
            } else {
                "-".into()
            }
        };
        let _ = writeln!(
            s,
            "| {x:.0} | {events} | {measured:.3e} | {model:.3e} | {} | {} |",
            ratio(model),
            ratio(theory)
        );
        x += if x < 140.0 { 10.0 } else { 20.0 };
    }
    let worst = curve
        .iter()
        .filter(|c| c.1 >= 100)
        .map(|c| (c.3 / c.2).max(c.2 / c.3))
        .fold(1.0f64, f64::max);
    let _ = write!(
        s,
        "\nWhere at least 100 events were measured, the model is within a factor {worst:.2} of the measured rate ({}).\n\n",
        if worst <= 2.0 {
            "passes the factor-2 check"
        } else {
            "FAILS the factor-2 check"
        }
    );
    // The fit of ν: the pooled factor for each.
    s += "## The fit of ν\n\nWorst factor between modelled (sum of M F(1, ν)) and measured P(S ≥ s), pooled, over s = 40, 45, ... where at least 100 events were measured; the model's mean and standard deviation against the measured.\n\n| ν | worst factor | model mean | model sd |\n|---|---|---|---|\n";
    for nu in 6..=16usize {
        let mut worst: f64 = 1.0;
        let mut x = 40.0;
        loop {
            let events = null.iter().filter(|v| v.s >= x).count();
            if events < 100 {
                break;
            }
            let r = verdict::decoy_tail(x, m, nu) / (events as f64 / n);
            worst = worst.max(r.max(1.0 / r));
            x += 5.0;
        }
        let v = nu as f64;
        let _ = writeln!(
            s,
            "| {nu} | {worst:.2} | {:.1} | {:.1} |",
            m as f64 * v / (v - 2.0),
            (m as f64 * 2.0 * v * v * (v - 1.0) / ((v - 2.0).powi(2) * (v - 4.0))).sqrt()
        );
    }
    let (mean, sd, _) = stats(&null.iter().map(|x| x.s).collect::<Vec<_>>());
    let _ = write!(
        s,
        "\nMeasured: mean {mean:.1}, standard deviation {sd:.1}.\n\n"
    );
    // The same per state and per mesh, at the quantiles the pooled data resolves.
    let mut per_mesh_worst = (1.0f64, String::new());
    s += "## Factor-2 check per mesh and state\n\nWorst ratio model / measured (either way) over s = 40..240 where at least 100 events were measured, and the readings' highest S against the modelled P(S ≥ that maximum) × readings (the expected number of readings so high).\n\n| mesh | state | readings | worst factor | max S | expected readings ≥ max |\n|---|---|---|---|---|---|\n";
    for mesh in &meshes {
        for state in ["unmarked", "wrong-key"] {
            let v: Vec<&&SurfaceSample> = null
                .iter()
                .filter(|x| x.mesh == *mesh && x.state == state)
                .collect();
            if v.is_empty() {
                continue;
            }
            let k = v.len() as f64;
            let mut worst: f64 = 1.0;
            let mut x = 40.0;
            while x <= 240.0 {
                let events = v.iter().filter(|s| s.s >= x).count();
                if events >= 100 {
                    let model = verdict::decoy_tail(x, m, nu);
                    let r = model / (events as f64 / k);
                    worst = worst.max(r.max(1.0 / r));
                }
                x += 5.0;
            }
            if worst > per_mesh_worst.0 {
                per_mesh_worst = (worst, format!("{mesh}, {state}"));
            }
            let max = v.iter().map(|s| s.s).fold(f64::NEG_INFINITY, f64::max);
            let _ = writeln!(
                s,
                "| {mesh} | {state} | {} | {worst:.2} | {max:.0} | {:.2} |",
                v.len(),
                verdict::decoy_tail(max, m, nu) * k
            );
        }
    }
    let _ = write!(
        s,
        "\nPer mesh the null varies about the pooled fit: the worst factor above is {:.2} ({}). The library's p_score is the pooled model: on a given mesh it is accurate to about that factor in the range measured (and, past it, to the model's shape, a sum of F(1, ν), whose polynomial tail is one region's z² alone). The fit of ν is on the same readings as the check (one parameter, 22,000 readings).\n",
        per_mesh_worst.0, per_mesh_worst.1
    );
    let found_null = null.iter().filter(|x| x.found).count();
    let _ = write!(
        s,
        "\nRaw-mode readings reported found: {found_null} of {} (raw mode is never found; the score is reported, the check value decides).\n",
        null.len()
    );
    for note in notes {
        let _ = writeln!(s, "\nNote: {note}");
    }
    s += "\nPlot: `plot-score.svg`.\n";
    write_file(&format!("{dir}/summary.md"), &s)?;
    // The plot: measured and modelled tails, and the owner's scores.
    let mut svg = svg_frame(
        "surface method: P(S >= s) without this key's mark",
        "decoy score S (M = 64)",
        "P(S >= s)",
    );
    let lo = -8;
    let py = log_axis(&mut svg, lo);
    let top = 400.0;
    let px = |x: f64| MARGIN + x.min(top) / top * (W - 2.0 * MARGIN);
    for x in (0..=400).step_by(50) {
        let _ = writeln!(
            svg,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{x}</text>",
            px(x as f64),
            H - MARGIN + 16.0
        );
    }
    let mut sorted: Vec<f64> = null.iter().map(|x| x.s).collect();
    sorted.sort_by(f64::total_cmp);
    let emp: Vec<(f64, f64)> = sorted
        .iter()
        .enumerate()
        .step_by((sorted.len() / 400).max(1))
        .map(|(i, &v)| (px(v), py((sorted.len() - i) as f64 / n)))
        .collect();
    let model: Vec<(f64, f64)> = (0..=200)
        .map(|i| {
            let x = i as f64 * 2.0;
            (px(x), py(verdict::decoy_tail(x, m, nu)))
        })
        .collect();
    polyline(
        &mut svg,
        &emp,
        "#d62728",
        false,
        "measured (unmarked, wrong keys)",
        0,
    );
    let theory: Vec<(f64, f64)> = (0..=200)
        .map(|i| {
            let x = i as f64 * 2.0;
            (px(x), py(verdict::decoy_tail(x, m, d)))
        })
        .collect();
    polyline(
        &mut svg,
        &model,
        "#1f77b4",
        true,
        &format!("model: sum of M F(1, {nu})"),
        1,
    );
    polyline(
        &mut svg,
        &theory,
        "#7f7f7f",
        true,
        &format!("theory: sum of M F(1, {d})"),
        2,
    );
    for x in samples.iter().filter(|x| x.state.starts_with("own")) {
        let colour = match x.state.as_str() {
            "own-key" => "#2ca02c",
            "own-noise-0.5%" => "#ff7f0e",
            _ => "#9467bd",
        };
        let _ = writeln!(
            svg,
            "<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\" stroke=\"{colour}\" stroke-width=\"1\"/>",
            px(x.s),
            H - MARGIN,
            H - MARGIN - 12.0
        );
    }
    let _ = writeln!(
        svg,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"end\" fill=\"#555\">ticks: own key (green), after noise 0.5 % (orange), smoothing 10 (purple); S &gt; {top} at the edge</text>",
        W - MARGIN - 5.0,
        MARGIN + 14.0 + 14.0 * 3.0
    );
    svg += "</svg>\n";
    write_file(&format!("{dir}/plot-score.svg"), &svg)
}

/// Reads a samples.csv written by `run_surface` (to redo the summary and plot with the
/// library's current model without measuring).
pub fn from_samples_surface(path: &str, out: &str, keys: usize) -> Result<(), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut samples = Vec::new();
    let mut notes = Vec::new();
    let default = spectralmark::SurfaceParams::default().wavelength;
    for (n, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || format!("{path}:{}: malformed line", n + 1);
        if f.len() < 8 {
            return Err(bad());
        }
        let bits = f[3].parse::<usize>().map_err(|_| bad())?;
        let wavelength = f[4].parse::<f64>().map_err(|_| bad())?;
        let s = f[5].parse::<f64>().map_err(|_| bad())?;
        if wavelength != default && f[1] == "unmarked" && f[2] == "0" {
            notes.push(format!(
                "{}: read and marked at wavelength {wavelength}",
                f[0]
            ));
        }
        samples.push(SurfaceSample {
            mesh: f[0].to_string(),
            state: f[1].to_string(),
            key: f[2].parse().map_err(|_| bad())?,
            bits,
            wavelength,
            s,
            p: verdict::decoy_tail(s, bits, verdict::SURFACE_NULL_DF),
            found: f[7] == "1",
        });
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {out}: {e}"))?;
    write_surface_csv(out, &samples)?;
    write_surface_summary(out, &samples, &notes, keys)
}

fn write_surface_csv(dir: &str, samples: &[SurfaceSample]) -> Result<(), String> {
    let mut csv = String::from("mesh,state,key,bits,wavelength,S,p_model,found\n");
    for x in samples {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{:.6},{:e},{}",
            x.mesh, x.state, x.key, x.bits, x.wavelength, x.s, x.p, x.found as u8
        );
    }
    write_file(&format!("{dir}/samples.csv"), &csv)
}
