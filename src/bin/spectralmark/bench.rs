//! `spectralmark bench`: the evaluation of the field on our own meshes. For each mesh, method
//! and seed: embed a random payload, measure distortion (MRMS, Hausdorff), detect without
//! attack, then after every attack level; write results.json, results.md (a Table 1 of
//! distortion, robustness tables, times), one SVG plot per mesh and attack family (bit error
//! rate and detection score against the level, `plot.rs`; the paper's Figs. 7 and 8 plot the
//! correlation 1 − 2 BER) and one PNG per mesh and method of what the mark does (`picture.rs`).

use spectralmark::eval::attacks::{Attack, SMOOTH_LAMBDA};
use spectralmark::eval::metrics;
use spectralmark::{METHODS, Mesh, Method, Params, SpectralParams};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::time::Instant;

/// A bench method: one of the library's methods at the paper preset, or the automatic preset
/// (`Params::auto`, the spectral bit rule) embedded at the mesh's own ladder level and read
/// after every attack by `detect_auto_with`, which picks the level.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BenchMethod {
    Paper(Method),
    Auto,
}

pub struct Options {
    pub meshes: Vec<String>,
    pub methods: Vec<BenchMethod>,
    pub seeds: u64,
    pub out: String,
    pub quick: bool,
    pub quiet: bool,
    /// A results.json of an earlier bench: (mesh, method, seed) runs found there with the same
    /// attack levels are taken from it instead of being run again (every run is deterministic).
    pub reuse: Option<String>,
}

/// The name in results.json, the tables and `--methods`: the library's name of the method
/// (`spectralmark::METHODS`), or "auto".
pub fn method_name(m: BenchMethod) -> &'static str {
    match m {
        BenchMethod::Paper(m) => m.name(),
        BenchMethod::Auto => "auto",
    }
}

impl std::fmt::Display for BenchMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(method_name(*self))
    }
}

/// Every bench method: the library's methods in the order of its table, then `auto`.
pub fn all_methods() -> Vec<BenchMethod> {
    METHODS
        .iter()
        .map(|m| BenchMethod::Paper(m.method))
        .chain([BenchMethod::Auto])
        .collect()
}

/// What `--methods` compares by default: every method of the library at its defaults.
pub fn default_methods() -> Vec<BenchMethod> {
    METHODS
        .iter()
        .map(|m| BenchMethod::Paper(m.method))
        .collect()
}

/// Ladder level k of the automatic preset that parameters are at (N = 70 · 2^k).
fn auto_level(p: &Params) -> u32 {
    let patches = p.as_spectral().map_or(70, |s: &SpectralParams| s.patches);
    (patches / 70).max(1).trailing_zeros()
}

/// A few levels of each family for a fast check (the CI run).
fn quick_attacks() -> Vec<Attack> {
    vec![
        Attack::Similarity,
        Attack::Reorder,
        Attack::Noise(0.001),
        Attack::Smooth {
            lambda: SMOOTH_LAMBDA,
            iterations: 5,
        },
        Attack::Quantize(9),
        Attack::Simplify(0.7),
    ]
}

/// One (mesh, method, seed) run.
struct Run {
    mesh: String,
    method: BenchMethod,
    seed: u64,
    mrms: f64,
    hausdorff: f64,
    /// Symmetric MSDM2 (Lavoué 2011) of the marked mesh against the original; NaN for a run
    /// reused from a results.json older than the column.
    msdm2: f64,
    embed_s: f64,
    detect_s: f64,
    /// (attack label, family, strength, bit errors) with "none" first; errors None when the
    /// attacked mesh could not be analysed at all (counts as BER 0.5).
    rows: Vec<(String, &'static str, f64, Option<usize>)>,
    /// Per row: the verdict with the embedding key (found) and the score with its modelled
    /// false-alarm probability; None when the attacked mesh could not be analysed.
    verdicts: Vec<Option<(bool, f64, f64)>>,
    /// Per row, for the `auto` method: the ladder level detection read (None otherwise, or
    /// when the attacked mesh could not be analysed).
    levels: Vec<Option<u32>>,
    /// Whether results.json has the verdict columns for this run: false for a run reused from
    /// a file older than them, which is then written back as it was.
    verdict_fields: bool,
    bits: usize,
}

/// The key of a seed's run.
fn key_bytes(seed: u64) -> String {
    format!("bench key {seed}")
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

pub fn run(
    opts: &Options,
    load: &dyn Fn(&str) -> Result<(Vec<[f64; 3]>, Vec<[u32; 3]>), String>,
) -> Result<(), String> {
    let attacks = if opts.quick {
        quick_attacks()
    } else {
        Attack::standard()
    };
    std::fs::create_dir_all(&opts.out).map_err(|e| format!("cannot create {}: {e}", opts.out))?;
    let mut earlier = match &opts.reuse {
        Some(file) => read_json(file, &attacks)?,
        None => Vec::new(),
    };
    let mut runs = Vec::new();
    for path in &opts.meshes {
        let (p, t) = load(path)?;
        let mesh = Mesh::new(&p, &t).map_err(|e| format!("{path}: {e}"))?;
        let name = std::path::Path::new(path)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(path)
            .to_string();
        for &method in &opts.methods {
            for seed in 0..opts.seeds {
                if let Some(k) = earlier
                    .iter()
                    .position(|r| r.mesh == name && r.method == method && r.seed == seed)
                {
                    if !opts.quiet {
                        eprintln!(
                            "bench: {name} {} seed {seed}: reused from {}",
                            method_name(method),
                            opts.reuse.as_deref().unwrap_or_default()
                        );
                    }
                    runs.push(earlier.swap_remove(k));
                    if seed == 0 {
                        // The picture needs the marked mesh: embed once more (deterministic).
                        let params = bench_params(method, &mesh);
                        let payload = payload_of(seed, params.payload_bits());
                        let out = spectralmark::embed(
                            &mesh,
                            key_bytes(seed).as_bytes(),
                            &payload,
                            &params,
                        )
                        .map_err(|e| format!("{path}: {e}"))?;
                        write_picture(&opts.out, &name, method, &p, &t, &out.positions)?;
                    }
                    continue;
                }
                let params = bench_params(method, &mesh);
                // Detection: the paper preset reads with the embedding's parameters, the
                // automatic one chooses the ladder level from the suspect (base: bits and
                // bit rule of the paper preset).
                let detect =
                    |m: &Mesh| -> spectralmark::Result<(spectralmark::Detection, Option<u32>)> {
                        match method {
                            BenchMethod::Paper(_) => {
                                spectralmark::detect(m, key_bytes(seed).as_bytes(), &params)
                                    .map(|d| (d, None))
                            }
                            BenchMethod::Auto => {
                                let base = Params {
                                    bits: params.bits,
                                    ..Params::default()
                                };
                                spectralmark::detect_auto_with(
                                    m,
                                    key_bytes(seed).as_bytes(),
                                    &base,
                                    &spectralmark::Control::default(),
                                )
                                .map(|(d, p)| (d, Some(auto_level(&p))))
                            }
                        }
                    };
                let key = key_bytes(seed);
                let payload = payload_of(seed, params.payload_bits());
                if !opts.quiet {
                    eprintln!(
                        "bench: {name} {} seed {seed}: embedding",
                        method_name(method)
                    );
                }
                let t0 = Instant::now();
                let out = spectralmark::embed(&mesh, key.as_bytes(), &payload, &params)
                    .map_err(|e| format!("{path}: {e}"))?;
                let embed_s = t0.elapsed().as_secs_f64();
                if seed == 0 {
                    write_picture(&opts.out, &name, method, &p, &t, &out.positions)?;
                }
                let d = metrics::distortion(&p, &t, &out.positions, &t);
                let marked = Mesh::new(&out.positions, &t).map_err(|e| e.to_string())?;
                let msdm2 = spectralmark::eval::msdm2::msdm2(&mesh, &marked).value;
                let t1 = Instant::now();
                let (own, own_level) = detect(&marked).map_err(|e| e.to_string())?;
                let detect_s = t1.elapsed().as_secs_f64();
                let errors = |b: &[bool]| b.iter().zip(&payload).filter(|(x, y)| x != y).count();
                let judged = |d: &spectralmark::Detection| {
                    (
                        d.verdict == spectralmark::Verdict::Found,
                        d.score,
                        d.p_false.min(d.p_score),
                    )
                };
                let mut rows = vec![("none".to_string(), "none", 0.0, Some(errors(&own.bits)))];
                let mut verdicts = vec![Some(judged(&own))];
                let mut levels = vec![own_level];
                for (i, attack) in attacks.iter().enumerate() {
                    if !opts.quiet {
                        eprintln!(
                            "bench: {name} {} seed {seed}: {attack}",
                            method_name(method)
                        );
                    }
                    let (q, u) =
                        attack.apply(&out.positions, &t, splitmix(seed ^ (i as u64) << 32));
                    let d = Mesh::new(&q, &u).ok().and_then(|m| detect(&m).ok());
                    let e = d.as_ref().map(|d| errors(&d.0.bits));
                    verdicts.push(d.as_ref().map(|d| judged(&d.0)));
                    levels.push(d.as_ref().and_then(|d| d.1));
                    rows.push((attack.to_string(), attack.family(), attack.strength(), e));
                }
                runs.push(Run {
                    mesh: name.clone(),
                    method,
                    seed,
                    mrms: d.mrms,
                    hausdorff: d.hausdorff,
                    msdm2,
                    embed_s,
                    detect_s,
                    rows,
                    verdicts,
                    levels,
                    verdict_fields: true,
                    bits: params.payload_bits(),
                });
            }
        }
    }
    write_json(&opts.out, &runs)?;
    write_markdown(&opts.out, &runs, &opts.methods)?;
    write_plots(&opts.out, &runs, &opts.methods)?;
    if !opts.quiet {
        eprintln!(
            "bench: wrote {}/results.json, results.md and plots",
            opts.out
        );
    }
    Ok(())
}

/// The parameters a bench method embeds with: 64 bits, raw; the surface-sync method with 32
/// check bits after them (96 carriers), which its search needs to tell the original's frame
/// on a cropped copy (its BER is that of the 64 payload bits).
fn bench_params(method: BenchMethod, mesh: &Mesh) -> Params {
    match method {
        BenchMethod::Paper(Method::SurfaceSync) => {
            Params::for_payload(Method::SurfaceSync, Params::default().bits)
        }
        BenchMethod::Paper(method) => Params::for_method(method),
        BenchMethod::Auto => Params::auto(mesh.vertex_count(), Params::default().bits),
    }
}

/// The random payload of a seed's run.
fn payload_of(seed: u64, bits: usize) -> Vec<bool> {
    (0..bits)
        .map(|i| splitmix(seed * 1000 + i as u64) & 1 == 1)
        .collect()
}

/// `picture-<mesh>-<method>.png`: the original, the marked mesh (seed 0) and their difference,
/// zoomed on the smoothest region (`picture::triple`), so a person can look at the mark.
fn write_picture(
    dir: &str,
    mesh: &str,
    method: BenchMethod,
    original: &[[f64; 3]],
    triangles: &[[u32; 3]],
    marked: &[[f64; 3]],
) -> Result<(), String> {
    let img = crate::picture::triple(
        original,
        triangles,
        marked,
        triangles,
        method_name(method),
        crate::picture::PANEL,
        crate::picture::ZOOM,
    )
    .map_err(|e| format!("{mesh}: {e}"))?;
    img.write_png(&format!("{dir}/picture-{mesh}-{}.png", method_name(method)))
}

fn ber(e: Option<usize>, bits: usize) -> f64 {
    e.map_or(0.5, |e| e as f64 / bits as f64)
}

fn write_json(dir: &str, runs: &[Run]) -> Result<(), String> {
    let mut s = String::from("[\n");
    for (k, r) in runs.iter().enumerate() {
        let rows: Vec<String> = r
            .rows
            .iter()
            .zip(&r.verdicts)
            .zip(&r.levels)
            .map(|(((label, fam, st, e), v), level)| {
                let errors = e.map_or("null".to_string(), |e| e.to_string());
                let verdict = match v {
                    _ if !r.verdict_fields => String::new(),
                    None => ",\"found\":null,\"score\":null,\"p_score\":null".to_string(),
                    Some((f, sc, p)) => {
                        format!(",\"found\":{f},\"score\":{sc:?},\"p_score\":{p:?}")
                    }
                };
                let level = level.map_or(String::new(), |k| format!(",\"level\":{k}"));
                format!("{{\"attack\":{label:?},\"family\":{fam:?},\"strength\":{st:?},\"bit_errors\":{errors},\"ber\":{:?}{verdict}{level}}}", ber(*e, r.bits))
            })
            .collect();
        let _ = write!(
            s,
            "  {{\"mesh\":{:?},\"method\":{:?},\"seed\":{},\"bits\":{},\"mrms\":{:?},\"hausdorff\":{:?}{},\"embed_s\":{:?},\"detect_s\":{:?},\"attacks\":[{}]}}{}\n",
            r.mesh,
            method_name(r.method),
            r.seed,
            r.bits,
            r.mrms,
            r.hausdorff,
            // Absent for a run reused from a file older than the column (written back as it was).
            if r.msdm2.is_finite() {
                format!(",\"msdm2\":{:?}", r.msdm2)
            } else {
                String::new()
            },
            r.embed_s,
            r.detect_s,
            rows.join(","),
            if k + 1 < runs.len() { "," } else { "" }
        );
    }
    s += "]\n";
    write_file(&format!("{dir}/results.json"), &s)
}

/// The value text of `"name":` in one JSON object of `write_json` (strings unquoted).
fn field<'a>(obj: &'a str, name: &str) -> Option<&'a str> {
    let start = obj.find(&format!("\"{name}\":"))? + name.len() + 3;
    let rest = &obj[start..];
    if let Some(text) = rest.strip_prefix('"') {
        return text.split('"').next();
    }
    rest.split([',', '}']).next()
}

/// Reads back what `write_json` wrote. Runs whose attack labels differ from `attacks` (another
/// attack list) are skipped, so a reused run always has the rows of a fresh one.
fn read_json(file: &str, attacks: &[Attack]) -> Result<Vec<Run>, String> {
    let text = std::fs::read_to_string(file).map_err(|e| format!("cannot read {file}: {e}"))?;
    let bad = || format!("{file}: not a results.json written by spectralmark bench");
    let methods = all_methods();
    let mut runs = Vec::new();
    for line in text.lines().filter(|l| l.trim_start().starts_with('{')) {
        let (head, rows) = line.split_once("\"attacks\":[").ok_or_else(bad)?;
        let num = |k: &str| -> Result<f64, String> {
            field(head, k).and_then(|v| v.parse().ok()).ok_or_else(bad)
        };
        let method_text = field(head, "method").ok_or_else(bad)?;
        let Some(&method) = methods.iter().find(|&&m| method_name(m) == method_text) else {
            continue;
        };
        let mut parsed = Vec::new();
        for row in rows.split("{\"attack\":").skip(1) {
            let row = format!("{{\"attack\":{row}");
            let label = field(&row, "attack").ok_or_else(bad)?.to_string();
            let errors = match field(&row, "bit_errors").ok_or_else(bad)? {
                "null" => None,
                v => Some(v.parse().map_err(|_| bad())?),
            };
            // The verdict columns, when the file has them (older results do not).
            let verdict = match (
                field(&row, "found"),
                field(&row, "score"),
                field(&row, "p_score"),
            ) {
                (Some(f), Some(s), Some(p)) => match (f.parse(), s.parse(), p.parse()) {
                    (Ok(f), Ok(s), Ok(p)) => Some((f, s, p)),
                    _ => None,
                },
                _ => None,
            };
            let level = field(&row, "level").and_then(|v| v.parse().ok());
            parsed.push((label, errors, verdict, level));
        }
        let same = parsed.len() == attacks.len() + 1
            && parsed[0].0 == "none"
            && parsed[1..]
                .iter()
                .zip(attacks)
                .all(|((l, ..), a)| *l == a.to_string());
        if !same {
            continue;
        }
        let verdicts = parsed.iter().map(|p| p.2).collect();
        let levels = parsed.iter().map(|p| p.3).collect();
        let mut out = vec![("none".to_string(), "none", 0.0, parsed[0].1)];
        for ((label, e, ..), a) in parsed.into_iter().skip(1).zip(attacks) {
            out.push((label, a.family(), a.strength(), e));
        }
        runs.push(Run {
            mesh: field(head, "mesh").ok_or_else(bad)?.to_string(),
            method,
            seed: num("seed")? as u64,
            mrms: num("mrms")?,
            hausdorff: num("hausdorff")?,
            msdm2: num("msdm2").unwrap_or(f64::NAN),
            embed_s: num("embed_s")?,
            detect_s: num("detect_s")?,
            rows: out,
            verdicts,
            levels,
            verdict_fields: rows.contains("\"found\":"),
            bits: num("bits")? as usize,
        });
    }
    Ok(runs)
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn meshes(runs: &[Run]) -> Vec<String> {
    let mut m: Vec<String> = Vec::new();
    for r in runs {
        if !m.contains(&r.mesh) {
            m.push(r.mesh.clone());
        }
    }
    m
}

/// `| first | method | method |` and its separator line.
fn table_header(first: &str, methods: &[BenchMethod]) -> String {
    let mut s = format!("| {first} |");
    for m in methods {
        let _ = write!(s, " {} |", method_name(*m));
    }
    s + "\n|---|" + &"---|".repeat(methods.len()) + "\n"
}

fn write_markdown(dir: &str, runs: &[Run], methods: &[BenchMethod]) -> Result<(), String> {
    let seeds = runs.iter().map(|r| r.seed).max().map_or(0, |s| s + 1);
    let mut s = format!(
        "# spectralmark bench\n\nMeans over {seeds} seed(s) (random payload and key per seed), 64 bits, blind detection. Written by `spectralmark bench`.\n\n## Distortion (MRMS x 1e-4, as the paper's Table 1; Hausdorff x 1e-4 in brackets; MSDM2 after the slash: the perceptual metric of Lavoué 2011, 0 unchanged, towards 1 very visible)\n\n"
    );
    s += &table_header("mesh", methods);
    for mesh in meshes(runs) {
        let _ = write!(s, "| {mesh} |");
        for &m in methods {
            let sel = || runs.iter().filter(|r| r.mesh == mesh && r.method == m);
            let _ = write!(
                s,
                " {:.2} ({:.1}) / {:.3} |",
                mean(sel().map(|r| r.mrms)) * 1e4,
                mean(sel().map(|r| r.hausdorff)) * 1e4,
                mean(sel().map(|r| r.msdm2))
            );
        }
        s += "\n";
    }
    s += "\n## Times (median embed / detect, seconds)\n\n";
    s += &table_header("mesh", methods);
    for mesh in meshes(runs) {
        let _ = write!(s, "| {mesh} |");
        for &m in methods {
            let med = |f: &dyn Fn(&Run) -> f64| {
                let mut v: Vec<f64> = runs
                    .iter()
                    .filter(|r| r.mesh == mesh && r.method == m)
                    .map(f)
                    .collect();
                v.sort_by(f64::total_cmp);
                v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
            };
            let _ = write!(
                s,
                " {:.2} / {:.2} |",
                med(&|r| r.embed_s),
                med(&|r| r.detect_s)
            );
        }
        s += "\n";
    }
    for mesh in meshes(runs) {
        let _ = write!(
            s,
            "\n## Robustness on {mesh}: bit error rate (correlation)\n\n"
        );
        s += &table_header("attack", methods);
        let first = runs.iter().find(|r| r.mesh == mesh).expect("mesh has runs");
        for (row, (label, ..)) in first.rows.iter().enumerate() {
            let _ = write!(s, "| {label} |");
            for &m in methods {
                let b = mean(
                    runs.iter()
                        .filter(|r| r.mesh == mesh && r.method == m)
                        .map(|r| ber(r.rows[row].3, r.bits)),
                );
                let _ = write!(s, " {b:.3} ({:.2}) |", 1.0 - 2.0 * b);
            }
            s += "\n";
        }
    }
    for mesh in meshes(runs) {
        let _ = write!(
            s,
            "\n## Verdict on {mesh}: found with the embedding key / runs (mean score; BER 0 runs not found)\n\nScore: fraction of carriers near ratio 1 (`verdict::score_count`), about 0.5 for an intact mark; found when an unmarked mesh would score as high with p <= 1e-4. Raw mode (no check bits): Cho methods are never found.\n\n"
        );
        s += &table_header("attack", methods);
        let first = runs.iter().find(|r| r.mesh == mesh).expect("mesh has runs");
        for (row, (label, ..)) in first.rows.iter().enumerate() {
            let _ = write!(s, "| {label} |");
            for &m in methods {
                let sel: Vec<&Run> = runs
                    .iter()
                    .filter(|r| r.mesh == mesh && r.method == m)
                    .collect();
                let found = sel
                    .iter()
                    .filter(|r| r.verdicts[row].is_some_and(|v| v.0))
                    .count();
                let missed = sel
                    .iter()
                    .filter(|r| r.rows[row].3 == Some(0) && !r.verdicts[row].is_some_and(|v| v.0))
                    .count();
                let score = mean(sel.iter().filter_map(|r| r.verdicts[row].map(|v| v.1)));
                // No score when every detection failed (a capacity error after heavy
                // simplification, say).
                let score = if score.is_nan() {
                    "—".to_string()
                } else {
                    format!("{score:.2}")
                };
                let _ = write!(s, " {found}/{} ({score}; {missed}) |", sel.len());
            }
            s += "\n";
        }
    }
    s += "\nPlots: `plot-<mesh>-<family>.svg` (bit error rate and detection score against the attack level, one series per method, identical series drawn once). Pictures: `picture-<mesh>-<method>.png` (original, marked with seed 0, difference; zoomed on the smoothest region).\n";
    write_file(&format!("{dir}/results.md"), &s)
}

/// One run as the plots see it: per attack row (with "none" first) its label, family, BER and
/// detection score (0 when the attacked mesh could not be analysed).
struct PlotRun {
    mesh: String,
    method: String,
    rows: Vec<(String, String, f64, f64)>,
}

fn write_plots(dir: &str, runs: &[Run], methods: &[BenchMethod]) -> Result<(), String> {
    let plot_runs: Vec<PlotRun> = methods
        .iter()
        .flat_map(|&m| runs.iter().filter(move |r| r.method == m))
        .map(|r| PlotRun {
            mesh: r.mesh.clone(),
            method: method_name(r.method).to_string(),
            rows: r
                .rows
                .iter()
                .zip(&r.verdicts)
                .map(|((label, fam, _, e), v)| {
                    (
                        label.clone(),
                        fam.to_string(),
                        ber(*e, r.bits),
                        v.map_or(0.0, |v| v.1),
                    )
                })
                .collect(),
        })
        .collect();
    draw_plots(dir, &plot_runs)
}

/// One plot per mesh and attack family of two levels or more (`plot::svg`), series in the
/// order their methods first appear in `runs`, each the mean over its seeds.
fn draw_plots(dir: &str, runs: &[PlotRun]) -> Result<(), String> {
    let mut names: Vec<&str> = Vec::new();
    for r in runs {
        if !names.contains(&r.method.as_str()) {
            names.push(&r.method);
        }
    }
    let mut meshes: Vec<&str> = Vec::new();
    for r in runs {
        if !meshes.contains(&r.mesh.as_str()) {
            meshes.push(&r.mesh);
        }
    }
    for mesh in meshes {
        let first = runs.iter().find(|r| r.mesh == mesh).expect("mesh has runs");
        let mut families: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
        for (i, (_, fam, ..)) in first.rows.iter().enumerate() {
            families.entry(fam).or_default().push(i);
        }
        for (fam, rows) in families {
            if rows.len() < 2 {
                continue;
            }
            let series = names
                .iter()
                .filter_map(|&name| {
                    let sel: Vec<&PlotRun> = runs
                        .iter()
                        .filter(|r| {
                            r.mesh == mesh && r.method == name && r.rows.len() == first.rows.len()
                        })
                        .collect();
                    if sel.is_empty() {
                        return None;
                    }
                    let at = |f: fn(&(String, String, f64, f64)) -> f64| -> Vec<f64> {
                        rows.iter()
                            .map(|&i| mean(sel.iter().map(|r| f(&r.rows[i]))))
                            .collect()
                    };
                    Some(crate::plot::Series {
                        name: name.to_string(),
                        ber: at(|r| r.2),
                        score: at(|r| r.3),
                    })
                })
                .collect();
            let plot = crate::plot::Plot {
                mesh: mesh.to_string(),
                family: fam.to_string(),
                labels: rows.iter().map(|&i| first.rows[i].0.clone()).collect(),
                series,
            };
            let file = format!("{dir}/plot-{mesh}-{}.svg", fam.replace(' ', "-"));
            write_file(&file, &crate::plot::svg(&plot))?;
        }
    }
    Ok(())
}

/// `bench --replot`: redraws the plots of a results.json into `dir` without running anything.
/// Every method in the file is drawn, also one the library no longer has (its numbers are
/// what was measured).
pub fn replot(file: &str, dir: &str) -> Result<(), String> {
    let text = std::fs::read_to_string(file).map_err(|e| format!("cannot read {file}: {e}"))?;
    let bad = || format!("{file}: not a results.json written by spectralmark bench");
    let mut runs = Vec::new();
    for line in text.lines().filter(|l| l.trim_start().starts_with('{')) {
        let (head, rows) = line.split_once("\"attacks\":[").ok_or_else(bad)?;
        let mut parsed = Vec::new();
        for row in rows.split("{\"attack\":").skip(1) {
            let row = format!("{{\"attack\":{row}");
            let num = |k: &str| field(&row, k).and_then(|v| v.parse::<f64>().ok());
            parsed.push((
                field(&row, "attack").ok_or_else(bad)?.to_string(),
                field(&row, "family").ok_or_else(bad)?.to_string(),
                num("ber").ok_or_else(bad)?,
                num("score").unwrap_or(0.0),
            ));
        }
        runs.push(PlotRun {
            mesh: field(head, "mesh").ok_or_else(bad)?.to_string(),
            method: field(head, "method").ok_or_else(bad)?.to_string(),
            rows: parsed,
        });
    }
    if runs.is_empty() {
        return Err(bad());
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {dir}: {e}"))?;
    draw_plots(dir, &runs)
}

/// Writes a result file atomically (`formats::atomic_write`): a failed or interrupted run
/// leaves the previous one whole.
fn write_file(path: &str, text: &str) -> Result<(), String> {
    spectralmark::formats::atomic_write_bytes(path, text.as_bytes())
        .map_err(|e| format!("cannot write {path}: {e}"))
}
