//! `spectralmark`: embed and blindly detect a watermark in mesh files.
//!
//! Exit codes: 0 success (for `detect`: watermark found, or no bit errors against
//! `--expect`); 1 other failure (e.g. a file cannot be written); 2 usage; 3 input (unreadable
//! file, unsupported format, invalid mesh); 4 capacity (mesh too small for the payload); 5 no
//! watermark found (`detect` without `--expect`); 6 bit errors against `--expect`; 130
//! interrupted (Ctrl-C during `embed` or `detect`: the work stops, no output file is written).

mod bench;
mod calibrate;
mod render;

use clap::builder::TypedValueParser as _;
use clap::{Parser, Subcommand};
use spectralmark::formats;
use spectralmark::{
    AutoPreset, Error, METHODS, Mesh, Method, MethodParams, Params, SpectralParams,
};
use std::io::IsTerminal;
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

/// A failure with the exit code that classifies it.
struct Fail {
    code: u8,
    msg: String,
}

const OTHER: u8 = 1;
const INPUT: u8 = 3;
const CAPACITY: u8 = 4;
const NOT_FOUND: u8 = 5;
const BIT_ERRORS: u8 = 6;
/// Interrupted by SIGINT (128 + 2, the shell's convention).
const INTERRUPTED: u8 = 130;

/// Set by the SIGINT handler; the progress callback then cancels the library call.
static SIGINT_SEEN: AtomicBool = AtomicBool::new(false);

extern "C" fn on_sigint(_: libc::c_int) {
    // A second Ctrl-C stops at once (e.g. while a large file is read, which no callback
    // watches), and so does one while an output file is being written: its temporary file
    // is removed and the target left as it was. Every call here is async-signal-safe.
    if SIGINT_SEEN.swap(true, Ordering::SeqCst) || formats::writing() {
        formats::remove_in_flight_temp_files();
        // SAFETY: _exit is async-signal-safe and ends the process without unwinding.
        unsafe { libc::_exit(INTERRUPTED as libc::c_int) };
    }
}

/// Ctrl-C cancels the running `embed` or `detect` (exit code 130, no output file).
fn catch_sigint() {
    let handler: extern "C" fn(libc::c_int) = on_sigint;
    // SAFETY: the handler only touches an atomic and calls _exit.
    unsafe {
        libc::signal(libc::SIGINT, handler as libc::sighandler_t);
    }
}

/// `Err(interrupted)` once Ctrl-C was pressed: checked before an output file is written.
fn not_interrupted() -> Result<(), Fail> {
    if SIGINT_SEEN.load(Ordering::SeqCst) {
        Err(interrupted())
    } else {
        Ok(())
    }
}

fn interrupted() -> Fail {
    Fail {
        code: INTERRUPTED,
        msg: "interrupted: nothing written".into(),
    }
}

fn fail(code: u8) -> impl Fn(String) -> Fail {
    move |msg| Fail { code, msg }
}

/// Library errors: capacity problems are the user's to fix by a smaller payload or mesh choice.
fn lib(path: &str) -> impl Fn(Error) -> Fail + '_ {
    move |e| {
        if matches!(e, Error::Cancelled) {
            return interrupted();
        }
        let code = match e {
            Error::Capacity { .. } | Error::TooFewVertices { .. } => CAPACITY,
            Error::InvalidParameter(_) | Error::PayloadLength { .. } | Error::EmptyKey => 2,
            _ => INPUT,
        };
        let hint = match e {
            Error::Capacity { .. } | Error::TooFewVertices { .. } => {
                " (use fewer bits, e.g. a shorter --payload, or fewer --patches)"
            }
            Error::NoVolume { .. } => {
                " (the method needs a closed solid: open or flat meshes are not supported yet)"
            }
            _ => "",
        };
        Fail {
            code,
            msg: format!("{path}: {e}{hint}"),
        }
    }
}

#[derive(Parser)]
#[command(
    name = "spectralmark",
    version,
    about = "Blind spectral watermarking of triangle meshes (Luo et al. 2009)",
    after_help = "Exit codes: 0 success (detect: watermark found, or no bit errors against --expect); 1 other failure (e.g. a file cannot be written); 2 usage; 3 input (unreadable file, unsupported format, invalid mesh); 4 capacity (mesh too small for the payload); 5 no watermark found (detect without --expect); 6 bit errors against --expect; 130 interrupted by Ctrl-C (embed, detect: no output file is written)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Worker threads (0: all cores). Results are identical for any value.
    #[arg(long, global = true, default_value_t = 0)]
    threads: usize,
    /// No progress or summary on stderr.
    #[arg(long, short, global = true)]
    quiet: bool,
    /// Show progress on stderr even when it is not a terminal (then one line per stage and
    /// about every 10 %, for logs). By default progress shows only on a terminal, as one line
    /// rewritten in place.
    #[arg(long, global = true, conflicts_with = "no_progress")]
    progress: bool,
    /// Never show progress.
    #[arg(long, global = true)]
    no_progress: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq, Debug)]
enum Preset {
    /// The paper's N = 70 patches, κ = 2 layers, one patch per bit.
    Paper,
    /// Beyond the paper: N = 70 · 2^k, κ = 2^(k+1) with the ladder level k from the vertex
    /// count (patches of about 500 vertices), each bit repeated over the patches available;
    /// the paper preset up to about 50,000 vertices. Detection tries the levels next to the
    /// suspect's own and reports the one it used.
    Auto,
}

#[derive(clap::Args, Clone)]
struct MethodArgs {
    /// Parameter preset: the paper's, or the automatic one that follows the mesh size (for
    /// the spectral method).
    #[arg(long, value_enum, default_value_t = Preset::Paper)]
    preset: Preset,
    /// Patches N (eq. 9) of the paper preset (default 70).
    #[arg(long)]
    patches: Option<usize>,
    /// Layers κ (eq. 7) of the paper preset (default 2).
    #[arg(long)]
    layers: Option<usize>,
    /// Embedding strength K (eq. 18), or the surface method's margin over the object's size
    /// (default: the method's, 15 for spectral, 3.2e-5 for surface).
    #[arg(long)]
    strength: Option<f64>,
    /// Detection threshold T (eq. 21); the surface method has none (its threshold is 0).
    /// (default: the method's, 2.25 for spectral).
    #[arg(long)]
    threshold: Option<f64>,
    /// Trimming α (eq. 5); by default the key chooses it.
    #[arg(long)]
    alpha: Option<f64>,
    /// Method: the paper's spectral method, the Cho et al. 2007 baselines, or the surface
    /// method (beyond the paper).
    #[arg(long, value_parser = method_parser(), default_value_t = Method::Spectral)]
    method: Method,
    /// Check bits c (0-32) carried after the payload: a CRC-32 of the payload truncated to c
    /// bits, so that detection can tell this key's watermark from anything else with
    /// false-alarm probability 2^-c. They take patches: M = payload bits + c. 0: raw mode.
    #[arg(long, default_value_t = 0)]
    check: usize,
}

/// The values of `--method`: the library's table of methods.
fn method_parser() -> impl clap::builder::TypedValueParser<Value = Method> {
    let names = METHODS
        .iter()
        .map(|m| clap::builder::PossibleValue::new(m.name()).help(m.description()));
    clap::builder::PossibleValuesParser::new(names)
        .map(|name: String| Method::from_name(&name).expect("clap admits the table's names only"))
}

/// The values of `bench --methods`: the table's methods at their defaults, and `auto`.
fn bench_method_parser() -> impl clap::builder::TypedValueParser<Value = bench::BenchMethod> {
    let names = bench::all_methods().into_iter().map(|m| {
        let value = clap::builder::PossibleValue::new(bench::method_name(m));
        match m {
            bench::BenchMethod::Auto => value
                .help("The automatic preset (spectral bit rule), detected by trying ladder levels"),
            bench::BenchMethod::Paper(_) => value,
        }
    });
    clap::builder::PossibleValuesParser::new(names).map(|name: String| {
        bench::all_methods()
            .into_iter()
            .find(|&m| bench::method_name(m) == name)
            .expect("clap admits the bench's names only")
    })
}

impl MethodArgs {
    /// Refuses combinations the automatic preset has no meaning for.
    fn check_preset(&self) -> Result<(), Fail> {
        if self.preset != Preset::Auto {
            return Ok(());
        }
        if self.method.info().auto_preset != AutoPreset::Ladder {
            let (ladder, other): (Vec<_>, Vec<_>) = METHODS
                .iter()
                .partition(|m| m.auto_preset == AutoPreset::Ladder);
            let ladder: Vec<&str> = ladder.iter().map(|m| m.name()).collect();
            let other: Vec<String> = other
                .iter()
                .map(|m| format!("the {} method", m.name()))
                .collect();
            let (last, rest) = other.split_last().expect("a method without the ladder");
            let other = match rest {
                [] => last.clone(),
                _ => format!("{} and {last}", rest.join(", ")),
            };
            return Err(Fail {
                code: 2,
                msg: format!(
                    "--preset auto is for --method {}: {other} have no patches (use --preset paper)",
                    ladder.join(" or "),
                ),
            });
        }
        if self.patches.is_some() || self.layers.is_some() {
            return Err(Fail {
                code: 2,
                msg: "--patches and --layers set the paper preset; --preset auto chooses N and κ from the mesh".into(),
            });
        }
        Ok(())
    }

    /// The parameters for a payload of `bits` bits (M = bits + check bits) on a mesh of
    /// `vertices` vertices: the paper preset, or the automatic one at the mesh's level.
    fn params_for(&self, bits: usize, vertices: usize) -> Params {
        let p = self.params(bits);
        match self.preset {
            Preset::Paper => p,
            Preset::Auto => p.at_auto_level(Params::auto_level_for(vertices)),
        }
    }

    /// The paper-preset parameters for a payload of `bits` bits (M = bits + check bits).
    fn params(&self, bits: usize) -> Params {
        let mut p = Params {
            check_bits: self.check,
            bits: bits + self.check,
            ..Params::for_method(self.method)
        };
        match &mut p.method {
            MethodParams::Spectral(s) => {
                *s = SpectralParams {
                    strength: self.strength.unwrap_or(s.strength),
                    threshold: self.threshold.unwrap_or(s.threshold),
                    ..self.patch_params()
                };
            }
            // The surface method's sign has no threshold: `--threshold` does not apply.
            MethodParams::Surface(s) => s.margin = self.strength.unwrap_or(s.margin),
            // Cho's α stays the paper's comparison preset.
            _ => {}
        }
        p
    }

    /// The patches of the arguments (N, κ, α; the paper preset's otherwise): the spectral
    /// method's, and for every method the segmentation `--segmentation-out` and `inspect`
    /// show.
    fn patch_params(&self) -> SpectralParams {
        let d = SpectralParams::default();
        SpectralParams {
            patches: self.patches.unwrap_or(d.patches),
            layers: self.layers.unwrap_or(d.layers),
            alpha: self.alpha,
            ..d
        }
    }

    /// The patches of `params`, or of the arguments for a method without patches: what the
    /// reports of N, κ and repeats show.
    fn patch_layout(&self, params: &Params) -> SpectralParams {
        params
            .as_spectral()
            .copied()
            .unwrap_or_else(|| self.patch_params())
    }

    /// `params` with `patch_layout`'s patches: what the patch segmentation
    /// (`spectralmark::analyse`) reads, for any method.
    fn patch_view(&self, params: &Params) -> Params {
        Params {
            method: self.patch_layout(params).into(),
            ..*params
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Embed a 64-bit payload into the bundled Stanford bunny, read it back blindly, and show
    /// what a few attacks leave of it.
    Demo {
        /// Mesh to use instead of the bundled bunny.
        #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/data/meshes/bunny.obj"))]
        mesh: String,
        /// Where to write the watermarked mesh.
        #[arg(long, default_value = "bunny-marked.obj")]
        output: String,
    },
    /// Watermark IN and write OUT (only vertex positions change; formats by extension:
    /// .obj .ply .off .stl).
    Embed {
        input: String,
        output: String,
        #[arg(long)]
        key: String,
        /// Payload as hex; its length in bits is 4 x the number of digits.
        #[arg(long, conflicts_with = "message")]
        payload: Option<String>,
        /// Payload as a short text (UTF-8, 8 bits per byte).
        #[arg(long)]
        message: Option<String>,
        /// Also write the mesh coloured by patch (PLY), and a PNG beside it.
        #[arg(long)]
        segmentation_out: Option<String>,
        /// Also write the mesh coloured by how far each vertex moved (PLY), and a PNG.
        #[arg(long)]
        distortion_out: Option<String>,
        #[command(flatten)]
        method: MethodArgs,
    },
    /// Read the watermark of IN blindly.
    Detect {
        input: String,
        #[arg(long)]
        key: String,
        #[arg(long, default_value_t = 64)]
        bits: usize,
        /// Expected payload (hex): report bit errors against it.
        #[arg(long)]
        expect: Option<String>,
        /// Print the payload also as text (for payloads embedded with --message).
        #[arg(long)]
        message: bool,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        method: MethodArgs,
    },
    /// The evaluation bench: distortion and robustness of each method under the standard
    /// attacks; writes results.json, results.md and SVG plots into --out.
    Bench {
        meshes: Vec<String>,
        /// Methods to compare (comma separated; default: every method of the library).
        #[arg(
            long,
            value_parser = bench_method_parser(),
            value_delimiter = ',',
            default_values_t = bench::default_methods()
        )]
        methods: Vec<bench::BenchMethod>,
        /// Random payloads and keys per mesh and method.
        #[arg(long, default_value_t = 3)]
        seeds: u64,
        #[arg(long, default_value = "bench")]
        out: String,
        /// A few attack levels only (for a quick check).
        #[arg(long)]
        quick: bool,
        /// An earlier results.json: runs of the same mesh, method, seed and attack levels are
        /// copied from it instead of run again (runs are deterministic).
        #[arg(long)]
        reuse: Option<String>,
    },
    /// Calibration of the verdict: scores and check passes of unmarked meshes and of wrong
    /// keys on marked meshes; writes samples.csv, summary.md and plots into --out.
    Calibrate {
        meshes: Vec<String>,
        /// Random keys per mesh.
        #[arg(long, default_value_t = 1000)]
        keys: usize,
        /// Output directory (default bench/calibration, bench/calibration/surface for the
        /// surface method).
        #[arg(long)]
        out: Option<String>,
        /// Method: spectral (the paper preset's score and check value) or surface (its
        /// decoy score).
        #[arg(long, value_parser = method_parser(), default_value_t = Method::Spectral)]
        method: Method,
        /// Leave out the generated smooth, noisy and CAD-like solids.
        #[arg(long)]
        no_generated: bool,
        /// Measure nothing: redo summary.md and the plots from this samples.csv.
        #[arg(long)]
        from_samples: Option<String>,
    },
    /// Mesh statistics, topology, volume moments, frame and the capacity at the paper preset.
    Inspect {
        input: String,
        /// Key deciding α (eq. 5); without it the paper's α = 0.1 is used.
        #[arg(long)]
        key: Option<String>,
        #[command(flatten)]
        method: MethodArgs,
    },
}

fn hex_to_bits(hex: &str) -> Result<Vec<bool>, String> {
    let hex = hex.trim_start_matches("0x");
    if hex.is_empty() {
        return Err("empty payload".into());
    }
    let mut bits = Vec::with_capacity(hex.len() * 4);
    for c in hex.chars() {
        let d = c
            .to_digit(16)
            .ok_or_else(|| format!("'{c}' is not a hex digit"))?;
        bits.extend((0..4).rev().map(|b| (d >> b) & 1 == 1));
    }
    Ok(bits)
}

fn bits_to_hex(bits: &[bool]) -> String {
    let mut s = String::new();
    for chunk in bits.chunks(4) {
        let d = chunk.iter().fold(0u32, |a, &b| (a << 1) | b as u32) << (4 - chunk.len());
        s.push(char::from_digit(d, 16).expect("nibble"));
    }
    s
}

fn message_to_bits(text: &str) -> Vec<bool> {
    text.bytes()
        .flat_map(|b| (0..8).rev().map(move |k| (b >> k) & 1 == 1))
        .collect()
}

fn bits_to_message(bits: &[bool]) -> String {
    let bytes: Vec<u8> = bits
        .chunks(8)
        .map(|c| c.iter().fold(0u8, |a, &b| (a << 1) | b as u8))
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

/// How progress shows on stderr.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Show {
    Off,
    /// One line rewritten in place (a terminal).
    Line,
    /// A line per stage and about every 10 % (a log).
    Log,
}

/// What the display last showed (for `Log`: the stage and the tenth reached; for `Line`: when
/// it was last drawn, to redraw a few times a second only).
#[derive(Default)]
struct Shown {
    drawn: bool,
    stage: Option<(&'static str, usize, u32, usize)>,
    tenth: usize,
    last: Option<std::time::Instant>,
}

/// Progress on stderr: the tool's own steps (reading, writing) and the library's reports.
struct Progress {
    show: Show,
    shown: Mutex<Shown>,
}

impl Progress {
    fn new(quiet: bool, force: bool, never: bool) -> Progress {
        let terminal = std::io::stderr().is_terminal();
        let show = if never || (quiet && !force) {
            Show::Off
        } else if terminal {
            Show::Line
        } else if force {
            Show::Log
        } else {
            Show::Off
        };
        Progress {
            show,
            shown: Mutex::new(Shown::default()),
        }
    }

    fn shown(&self) -> std::sync::MutexGuard<'_, Shown> {
        self.shown.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// One of the tool's own steps ("reading", "writing").
    fn step(&self, what: &str) {
        match self.show {
            Show::Off => {}
            Show::Line => {
                let mut s = self.shown();
                if s.drawn {
                    eprintln!();
                    s.drawn = false;
                }
                eprint!("\r\x1b[2K{what}...");
            }
            Show::Log => {
                eprintln!("{what}...");
                self.shown().stage = None;
            }
        }
    }

    /// One report of the library's call `what` ("embed", "detect"). Returns whether to go on:
    /// false once Ctrl-C was pressed.
    fn report(&self, what: &str, p: &spectralmark::Progress) -> bool {
        if self.show != Show::Off {
            let stage = match p.stage {
                spectralmark::Stage::Segment => "segmenting",
                spectralmark::Stage::Patches => "patches",
            };
            let mut text = format!("{what}: ");
            if p.level > 0 {
                text += &format!("level {}: ", p.level);
            }
            if what == "embed" {
                text += &format!("round {}: ", p.round);
            }
            text += &format!("{stage} {}/{}", p.done, p.total);
            let mut s = self.shown();
            let key = (stage, p.round, p.level, p.total);
            let tenth = if p.total == 0 {
                10
            } else {
                p.done * 10 / p.total
            };
            let fresh = s.stage != Some(key);
            match self.show {
                Show::Line => {
                    let now = std::time::Instant::now();
                    let due = s
                        .last
                        .is_none_or(|t| now.duration_since(t).as_millis() >= 100);
                    if fresh || due || p.done == p.total {
                        eprint!("\r\x1b[2K{text}");
                        s.last = Some(now);
                        s.drawn = true;
                    }
                }
                Show::Log => {
                    if fresh || tenth > s.tenth {
                        eprintln!("{text}");
                    }
                }
                Show::Off => {}
            }
            s.stage = Some(key);
            s.tenth = tenth;
        }
        !SIGINT_SEEN.load(Ordering::SeqCst)
    }

    /// Ends the display: a line of the library's progress is finished with a newline, one
    /// of the tool's own steps is erased.
    fn done(&self) {
        let mut s = self.shown();
        if self.show == Show::Line {
            if s.drawn {
                eprintln!();
            } else {
                eprint!("\r\x1b[2K");
            }
        }
        s.drawn = false;
        s.stage = None;
    }
}

fn load(path: &str) -> Result<formats::MeshFile, Fail> {
    let f = formats::read(path).map_err(fail(INPUT))?;
    Mesh::new(&f.positions, &f.triangles).map_err(lib(path))?;
    Ok(f)
}

fn bit_errors(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

fn run(cli: Cli) -> Result<(), Fail> {
    let progress = Progress::new(cli.quiet, cli.progress, cli.no_progress);
    let quiet = cli.quiet;
    match cli.command {
        Command::Demo { mesh, output } => demo(&mesh, &output, &progress),
        Command::Embed {
            input,
            output,
            key,
            payload,
            message,
            segmentation_out,
            distortion_out,
            method,
        } => {
            let bits = match (&payload, &message) {
                (_, Some(m)) => message_to_bits(m),
                (Some(h), None) => hex_to_bits(h).map_err(fail(2))?,
                (None, None) => hex_to_bits("5a17c0de2026beef").expect("valid"),
            };
            formats::Kind::of(&output).map_err(fail(2))?;
            method.check_preset()?;
            catch_sigint();
            progress.step("reading");
            let file = load(&input)?;
            let mesh = Mesh::new(&file.positions, &file.triangles).map_err(lib(&input))?;
            if !quiet {
                for note in topology_notes(&mesh) {
                    eprintln!("note: {input}: {note}");
                }
            }
            let params = method.params_for(bits.len(), mesh.vertex_count());
            progress.step("embedding");
            let cb = |p: &spectralmark::Progress| progress.report("embed", p);
            let out = spectralmark::embed_with(
                &mesh,
                key.as_bytes(),
                &bits,
                &params,
                &spectralmark::Control::new(&cb),
            )
            .map_err(lib(&input));
            progress.done();
            let out = out?;
            // Written only after a successful embedding, and not once Ctrl-C was pressed.
            not_interrupted()?;
            progress.step("writing");
            file.write(&output, &out.positions).map_err(fail(OTHER))?;
            if let Some(path) = segmentation_out {
                let an = spectralmark::analyse(
                    &mesh,
                    &file.positions,
                    key.as_bytes(),
                    &method.patch_view(&params),
                )
                .map_err(lib(&input))?;
                let seg = &an.segmentation;
                let usable: Vec<bool> = seg.patches.iter().map(|p| p.usable).collect();
                let colours = render::patch_colours(&seg.labels, &usable);
                picture(&path, &file.positions, &file.triangles, &colours, &an.frame)?;
            }
            if let Some(path) = distortion_out {
                let moved: Vec<f64> = file
                    .positions
                    .iter()
                    .zip(&out.positions)
                    .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt())
                    .collect();
                let frame = spectralmark::frame(&mesh).map_err(lib(&input))?;
                picture(
                    &path,
                    &out.positions,
                    &file.triangles,
                    &render::heat_colours(&moved),
                    &frame,
                )?;
            }
            progress.done();
            let r = &out.report;
            if !quiet {
                if method.preset == Preset::Auto {
                    let sp = method.patch_layout(&params);
                    eprintln!(
                        "preset auto: level {} (N = {}, κ = {}, repeats = {})",
                        auto_level(&sp),
                        sp.patches,
                        sp.layers,
                        sp.repeats
                    );
                }
                eprintln!(
                    "embedded {} bits into {} of {} usable patches; smallest margin {:.3} after {} round(s){}",
                    r.bits,
                    r.patches_used,
                    r.capacity,
                    r.min_margin,
                    r.iterations,
                    if r.min_margin > 1.0 {
                        ""
                    } else {
                        " (WARNING: some bits will not read back)"
                    }
                );
            }
            Ok(())
        }
        Command::Detect {
            input,
            key,
            bits,
            expect,
            message,
            json,
            method,
        } => {
            let expect = expect
                .map(|h| hex_to_bits(&h))
                .transpose()
                .map_err(fail(2))?;
            let bits = expect.as_ref().map_or(bits, Vec::len);
            method.check_preset()?;
            catch_sigint();
            progress.step("reading");
            let file = load(&input)?;
            let mesh = Mesh::new(&file.positions, &file.triangles).map_err(lib(&input))?;
            progress.step("detecting");
            let cb = |p: &spectralmark::Progress| progress.report("detect", p);
            let ctl = spectralmark::Control::new(&cb);
            let base = method.params(bits);
            let res = match method.preset {
                Preset::Paper => {
                    spectralmark::detect_with(&mesh, key.as_bytes(), &base, &ctl).map(|d| (d, base))
                }
                Preset::Auto => spectralmark::detect_auto_with(&mesh, key.as_bytes(), &base, &ctl),
            };
            progress.done();
            let (d, params) = res.map_err(lib(&input))?;
            not_interrupted()?;
            let sp = method.patch_layout(&params);
            let level = match method.preset {
                Preset::Paper => None,
                Preset::Auto => Some(auto_level(&sp)),
            };
            let payload = d.payload();
            let errors = expect.as_ref().map(|e| bit_errors(e, payload));
            let found = d.verdict == spectralmark::Verdict::Found;
            let hex = bits_to_hex(payload);
            let (k0, k1) = params.method.counts(&d.ratios);
            let check = match d.check {
                None => "null".to_string(),
                Some(ok) => ok.to_string(),
            };
            if json {
                let ratios: Vec<String> = d.ratios.iter().map(|r| format!("{r:?}")).collect();
                let mut s = format!(
                    "{{\"verdict\":\"{}\",\"found\":{found},\"p_false\":{:?},\"score\":{:?},\"p_score\":{:?},\"check\":{check},\"check_bits\":{},\"payload\":\"{hex}\",\"bits\":{},\"carriers_near_1\":{k0},\"carriers_near_k\":{k1},\"ratios\":[{}],\"min_margin\":{:?}",
                    if found { "found" } else { "not found" },
                    d.p_false,
                    d.score,
                    d.p_score,
                    params.check_bits,
                    payload.len(),
                    ratios.join(","),
                    d.min_margin
                );
                if let Some(e) = errors {
                    s += &format!(",\"bit_errors\":{e}");
                }
                s += &format!(
                    ",\"preset\":\"{}\",\"level\":{},\"patches\":{},\"layers\":{},\"repeats\":{}",
                    if level.is_some() { "auto" } else { "paper" },
                    level.map_or("null".to_string(), |k| k.to_string()),
                    sp.patches,
                    sp.layers,
                    sp.repeats
                );
                println!("{s}}}");
            } else {
                let n = d.bits.len();
                let why = match d.check {
                    Some(true) => format!("check value matches ({} bits)", params.check_bits),
                    Some(false) => format!("check value does not match ({} bits)", params.check_bits),
                    None => "raw mode: no check value, so another key's mark with the same segmentation would score alike".to_string(),
                };
                if found {
                    println!("watermark found (p_false = {:.3e})", d.p_false);
                    println!("payload {hex}");
                } else {
                    println!("no watermark found");
                    println!("best guess (unreliable) {hex}");
                }
                if message {
                    println!(
                        "message {:?}{}",
                        bits_to_message(payload),
                        if found {
                            ""
                        } else {
                            " (best guess, unreliable)"
                        }
                    );
                }
                println!(
                    "score {:.3}: {k0} of {n} carriers near ratio 1 where embedding puts a 0, {k1} near K (an unmarked mesh scores this high with p = {:.3e})",
                    d.score, d.p_score
                );
                println!("{why}");
                println!("smallest margin {:.3} (1 = on the threshold)", d.min_margin);
                if let Some(k) = level {
                    println!(
                        "preset auto: read at level {k} (N = {}, κ = {}, repeats = {})",
                        sp.patches, sp.layers, sp.repeats
                    );
                }
            }
            if let Some(e) = errors {
                if !json {
                    println!("bit errors {e} / {}", payload.len());
                }
                if e > 0 {
                    return Err(Fail {
                        code: BIT_ERRORS,
                        msg: format!("{e} bit errors against the expected payload"),
                    });
                }
            }
            // With --expect the bit errors decide: n bits matching a payload known in advance
            // are evidence of their own (chance 2^-n).
            if !found && expect.is_none() {
                return Err(Fail {
                    code: NOT_FOUND,
                    msg: "no watermark found".into(),
                });
            }
            Ok(())
        }
        Command::Inspect { input, key, method } => inspect(&input, key.as_deref(), &method),
        Command::Calibrate {
            meshes,
            keys,
            out,
            no_generated,
            from_samples,
            method,
        } => {
            let surface = match method {
                Method::Spectral => false,
                Method::Surface => true,
                _ => {
                    return Err(Fail {
                        code: 2,
                        msg: "calibrate covers the spectral and surface methods".into(),
                    });
                }
            };
            let out = out.unwrap_or_else(|| {
                if surface {
                    "bench/calibration/surface"
                } else {
                    "bench/calibration"
                }
                .into()
            });
            if let Some(path) = from_samples {
                if surface {
                    return calibrate::from_samples_surface(&path, &out, keys).map_err(fail(INPUT));
                }
                return calibrate::from_samples(&path, &out, keys).map_err(fail(INPUT));
            }
            let opts = calibrate::Options {
                meshes,
                keys,
                out,
                generated: !no_generated,
                quiet,
            };
            let load = |path: &str| {
                let f = formats::read(path)?;
                Ok((f.positions, f.triangles))
            };
            if surface {
                calibrate::run_surface(&opts, &load).map_err(fail(INPUT))
            } else {
                calibrate::run(&opts, &load).map_err(fail(INPUT))
            }
        }
        Command::Bench {
            meshes,
            methods,
            seeds,
            out,
            quick,
            reuse,
        } => {
            if meshes.is_empty() {
                return Err(Fail {
                    code: 2,
                    msg: "bench needs at least one mesh".into(),
                });
            }
            let opts = bench::Options {
                meshes,
                methods,
                seeds,
                out,
                quick,
                quiet,
                reuse,
            };
            bench::run(&opts, &|path| {
                let f = formats::read(path)?;
                Ok((f.positions, f.triangles))
            })
            .map_err(fail(INPUT))
        }
    }
}

/// Ladder level k of the automatic preset that parameters are at (N = 70 · 2^k).
fn auto_level(p: &SpectralParams) -> u32 {
    (p.patches / 70).max(1).trailing_zeros()
}

/// What the method does with an imperfect mesh, in words a person can act on.
fn topology_notes(mesh: &Mesh) -> Vec<String> {
    let t = mesh.topology();
    let mut notes = Vec::new();
    if t.boundary_loops > 0 {
        notes.push(format!("open mesh ({} holes): the holes are closed virtually for the alignment only; the file is not changed there", t.boundary_loops));
    }
    if t.non_manifold_edges > 0 {
        notes.push(format!(
            "{} non-manifold edges: analysed as they are",
            t.non_manifold_edges
        ));
    }
    if t.welded_duplicates > 0 {
        notes.push(format!(
            "{} duplicate vertices: welded for the analysis, moved together",
            t.welded_duplicates
        ));
    }
    if t.parts > 1 {
        notes.push(format!(
            "{} separate parts: aligned and segmented as one object",
            t.parts
        ));
    }
    notes
}

/// Writes a coloured PLY and a PNG rendering beside it.
fn picture(
    path: &str,
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    colours: &[[u8; 3]],
    frame: &spectralmark::Frame,
) -> Result<(), Fail> {
    formats::atomic_write_bytes(
        path,
        &formats::coloured_ply(positions, triangles, Some(colours)),
    )
    .map_err(|e| Fail {
        code: OTHER,
        msg: format!("cannot write {path}: {e}"),
    })?;
    let png = std::path::Path::new(path).with_extension("png");
    render::png(
        png.to_str().unwrap_or("picture.png"),
        positions,
        triangles,
        colours,
        frame,
        800,
    )
    .map_err(fail(OTHER))
}

fn inspect(input: &str, key: Option<&str>, method: &MethodArgs) -> Result<(), Fail> {
    method.check_preset()?;
    let file = formats::read(input).map_err(fail(INPUT))?;
    let (p, t) = (&file.positions, &file.triangles);
    println!("file        {input} ({:?})", file.kind);
    println!("vertices    {}", p.len());
    println!(
        "faces       {} ({} triangles after triangulation)",
        file.polygons,
        t.len()
    );
    let mesh = Mesh::new(p, t).map_err(lib(input))?;
    let topo = mesh.topology();
    println!("parts       {}", topo.parts);
    println!(
        "closed      {}",
        if topo.boundary_edges == 0 {
            "yes".to_string()
        } else {
            format!(
                "no: {} boundary loops ({} edges), closed virtually by fans for the moments",
                topo.boundary_loops, topo.boundary_edges
            )
        }
    );
    println!(
        "manifold    {}",
        if topo.non_manifold_edges == 0 {
            "yes (edges)".to_string()
        } else {
            format!(
                "no: {} edges with more than two faces (analysed as they are)",
                topo.non_manifold_edges
            )
        }
    );
    println!(
        "duplicates  {} vertices coincide with an earlier one (welded for the analysis, moved together)",
        topo.welded_duplicates
    );
    println!(
        "degenerate  {} faces (no area, no moments); isolated vertices {} (never moved)",
        topo.degenerate_faces, topo.isolated_vertices
    );
    let m = spectralmark::volume_moments(&mesh).map_err(lib(input))?;
    println!(
        "volume      {:.6e}{}",
        m.volume,
        if m.signed_volume < 0.0 {
            " (faces wind inward; treated as outward)"
        } else {
            ""
        }
    );
    println!(
        "centre      {:.6e} {:.6e} {:.6e}",
        m.centre[0], m.centre[1], m.centre[2]
    );
    let f = spectralmark::frame(&mesh).map_err(lib(input))?;
    for (i, w) in f.axes.iter().enumerate() {
        println!(
            "axis w{}     {:+.6} {:+.6} {:+.6}  (δ{} = {:.6e})",
            i + 1,
            w[0],
            w[1],
            w[2],
            i + 1,
            f.eigenvalues[i]
        );
    }
    println!("M300, M030  {:.6e}, {:.6e}", f.m300, f.m030);
    // Issue 27: how decisively the sign rule and the eigenvalues fix the frame, in words.
    for (i, &s) in f.skew.iter().enumerate() {
        let words = if s >= spectralmark::align::DECISIVE_SKEW {
            "decisive".to_string()
        } else {
            format!(
                "not decisive: the object is almost mirror-symmetric across the plane normal to w{}, so a mild edit can flip this axis; detection with check bits tries both orientations",
                i + 1
            )
        };
        println!("skewness w{} {s:.4}  ({words})", i + 1);
    }
    for (i, j) in [(0usize, 1usize), (1, 2)] {
        let r = f.eigenvalues[j] / f.eigenvalues[i];
        if r > spectralmark::align::NEAR_EQUAL_MOMENTS {
            println!(
                "axes w{} w{}  nearly equal second moments (δ{}/δ{} = {r:.4}): the object is nearly round in that plane, the two axes are ill-defined there, and a mark placed by them may not survive edits",
                i + 1,
                j + 1,
                j + 1,
                i + 1
            );
        }
    }
    let mut params = method.patch_view(&method.params_for(1, p.len()));
    let sp = params
        .as_spectral_mut()
        .expect("a patch view is the spectral method's");
    if key.is_none() {
        sp.alpha = sp.alpha.or(Some(0.1));
    }
    let sp = *sp;
    let an = spectralmark::analyse(&mesh, p, key.unwrap_or("inspect").as_bytes(), &params)
        .map_err(lib(input))?;
    let seg = &an.segmentation;
    let mut sizes: Vec<usize> = seg
        .patches
        .iter()
        .filter(|q| q.usable)
        .map(|q| q.vertices.len())
        .collect();
    sizes.sort_unstable();
    let alpha = sp
        .alpha
        .map_or("from the key".to_string(), |a| format!("{a}"));
    println!(
        "patches     {} (N = {}, κ = {}, α = {alpha}), {} usable",
        seg.patches.len(),
        sp.patches,
        sp.layers,
        an.capacity
    );
    if !sizes.is_empty() {
        println!(
            "patch size  {} / {} / {} vertices (min / median / max)",
            sizes[0],
            sizes[sizes.len() / 2],
            sizes[sizes.len() - 1]
        );
    }
    let preset = match method.preset {
        Preset::Paper => "paper",
        Preset::Auto => "auto",
    };
    println!("capacity    {} bits (the {preset} preset)", an.capacity);
    let level = Params::auto_level_for(p.len());
    let m = 64 + method.check;
    let auto = *Params {
        bits: m,
        ..Params::default()
    }
    .at_auto_level(level)
    .as_spectral()
    .expect("the automatic preset is the spectral method's");
    println!(
        "auto preset level {level}: N = {}, κ = {}, repeats = {} for M = {m} bits{}",
        auto.patches,
        auto.layers,
        auto.repeats,
        if level == 0 && auto.repeats == 1 {
            " (= the paper preset)"
        } else {
            ""
        }
    );
    Ok(())
}

fn demo(path: &str, output: &str, progress: &Progress) -> Result<(), Fail> {
    let (key, payload) = ("spectralmark demo key", "5a17c0de2026beef");
    let bits = hex_to_bits(payload).expect("valid");
    let file = load(path)?;
    let m = Mesh::new(&file.positions, &file.triangles).map_err(lib(path))?;
    println!(
        "mesh      {path}: {} vertices, {} triangles",
        m.vertex_count(),
        m.triangle_count()
    );
    let params = Params::default();
    progress.step("embedding");
    let t0 = std::time::Instant::now();
    let out = spectralmark::embed(&m, key.as_bytes(), &bits, &params).map_err(lib(path))?;
    let r = &out.report;
    progress.done();
    println!(
        "embed     {payload} into {} of {} usable patches in {:.2} s ({} round(s), smallest margin {:.3})",
        r.patches_used,
        r.capacity,
        t0.elapsed().as_secs_f64(),
        r.iterations,
        r.min_margin
    );
    file.write(output, &out.positions).map_err(fail(OTHER))?;
    let back = load(output)?;
    let m2 = Mesh::new(&back.positions, &back.triangles).map_err(lib(output))?;
    progress.step("detecting");
    let t1 = std::time::Instant::now();
    let d = spectralmark::detect(&m2, key.as_bytes(), &params).map_err(lib(output))?;
    progress.done();
    let errors = bit_errors(&bits, &d.bits);
    println!(
        "detect    {} from {output} (blind) in {:.2} s: {errors} bit errors of {}, smallest margin {:.3}",
        bits_to_hex(&d.bits),
        t1.elapsed().as_secs_f64(),
        bits.len(),
        d.min_margin
    );
    if errors > 0 {
        return Err(Fail {
            code: BIT_ERRORS,
            msg: format!("{errors} bit errors without any attack"),
        });
    }
    use spectralmark::eval::attacks::{Attack, SMOOTH_LAMBDA};
    let attacks = [
        Attack::Similarity,
        Attack::Reorder,
        Attack::Noise(0.001),
        Attack::Noise(0.003),
        Attack::Quantize(10),
        Attack::Quantize(8),
        Attack::Smooth {
            lambda: SMOOTH_LAMBDA,
            iterations: 5,
        },
        Attack::Simplify(0.9),
    ];
    println!();
    println!(
        "{:<34} {:>10} {:>8}",
        "attack (then blind detection)", "bit errors", "BER"
    );
    for (i, attack) in attacks.iter().enumerate() {
        progress.step(&format!("attack: {attack}"));
        let (q, u) = attack.apply(&out.positions, &file.triangles, 1000 + i as u64);
        let row = Mesh::new(&q, &u).map_err(|e| e.to_string()).and_then(|am| {
            spectralmark::detect(&am, key.as_bytes(), &params).map_err(|e| e.to_string())
        });
        progress.done();
        match row {
            Ok(d) => {
                let e = bit_errors(&bits, &d.bits);
                let count = format!("{e} / {}", bits.len());
                println!(
                    "{:<34} {count:>10} {:>8.3}",
                    attack.to_string(),
                    e as f64 / bits.len() as f64
                );
            }
            Err(e) => println!("{:<34} {:>10} ({e})", attack.to_string(), "-"),
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    // A closed pipe (`spectralmark inspect x.obj | head`) ends the tool quietly, as for any
    // Unix filter, instead of a panic on the next print.
    // SAFETY: restoring the default disposition of one signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // Output files are written atomically; a signal removes the one being written, and
    // SIGXFSZ is ignored so that RLIMIT_FSIZE makes the write fail cleanly.
    formats::install_signal_cleanup();
    let cli = Cli::parse();
    if cli.threads > 0 {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(cli.threads)
            .build_global()
        {
            eprintln!("spectralmark: cannot set threads: {e}");
            return ExitCode::from(OTHER);
        }
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("spectralmark: {}", f.msg);
            ExitCode::from(f.code)
        }
    }
}
