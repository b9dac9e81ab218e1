//! `spectralmark`: embed and blindly detect a watermark in mesh files.
//!
//! Exit codes: 0 success (for `detect`: watermark found, or no bit errors against
//! `--expect`); 1 other failure (e.g. a file cannot be written); 2 usage; 3 input (unreadable
//! file, unsupported format, invalid mesh); 4 capacity (mesh too small for the payload, or no mark within --max-msdm2); 5 no
//! watermark found (`detect` without `--expect`); 6 bit errors against `--expect`; 130
//! interrupted (Ctrl-C during `embed` or `detect`: the work stops, no output file is written).

mod batch;
mod bench;
mod calibrate;
mod picture;
mod plot;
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
            // A budget the payload cannot be carried within is the payload's or the budget's
            // to change, like a mesh too small for it: not a bad input file.
            Error::Capacity { .. }
            | Error::TooFewVertices { .. }
            | Error::PerceptualBudget { .. } => CAPACITY,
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
    about = "Invisible, robust, blind watermarking of triangle meshes. Defaults: the library chooses the method (surface, the most robust) and carries 32 check bits, so that `detect FILE --key KEY` alone says whether the file carries this key's mark. The paper's method (Luo et al. 2009): --method spectral --check 0",
    after_help = "Exit codes: 0 success (detect: watermark found, or no bit errors against --expect); 1 other failure (e.g. a file cannot be written); 2 usage; 3 input (unreadable file, unsupported format, invalid mesh); 4 capacity (mesh too small for the payload, or no mark within --max-msdm2); 5 no watermark found (detect without --expect); 6 bit errors against --expect; 130 interrupted by Ctrl-C (embed, detect: no output file is written). With --batch: 0 if every row is ok or skipped (detect: and every file carries a mark), else the code of the first failed row in manifest order (1, 2, 3 or 4), else 5 (detect: some file carries no mark); 130 after Ctrl-C (the rows done are in the report)."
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
    /// (naming either implies --method spectral; default paper.)
    #[arg(long = "preset", value_enum)]
    preset_arg: Option<Preset>,
    /// Patches N (eq. 9) of the paper preset (default 70).
    #[arg(long)]
    patches: Option<usize>,
    /// Layers κ (eq. 7) of the paper preset (default 2).
    #[arg(long)]
    layers: Option<usize>,
    /// Embedding strength K (eq. 18), or the surface methods' margin over the object's size
    /// (default: the method's, 15 for spectral, 3.3e-6 for surface-sync, 3.2e-5 for surface).
    #[arg(long)]
    strength: Option<f64>,
    /// Detection threshold T (eq. 21); the surface method has none (its threshold is 0).
    /// (default: the method's, 2.25 for spectral).
    #[arg(long)]
    threshold: Option<f64>,
    /// Trimming α (eq. 5); by default the key chooses it.
    #[arg(long)]
    alpha: Option<f64>,
    /// Method. Default for embed: the library chooses (surface, the most robust; on a mesh it
    /// cannot carry the payload on, the next that can, and it says which). Default for
    /// detect: every method is tried, and the one that found the mark is reported. Naming a
    /// method embeds or reads that one only (the paper's reproduction: --method spectral
    /// --check 0).
    #[arg(long, value_parser = method_parser())]
    method: Option<Method>,
    /// Check bits c (0-32, default 32) carried after the payload: a CRC-32 of the payload
    /// truncated to c bits, so that detection tells this key's watermark from anything else
    /// (false-alarm probability about 2^-(c-1) per reading). The payload, its check value and
    /// zero padding fill M = 64, 80 or 96 carriers (48-bit payload: 80); with an explicit
    /// --check, M = payload bits + c (detection then needs --bits for payloads other than 64
    /// bits). 0: raw mode, M = payload bits, and detection reports the bits unverified, never
    /// "found".
    #[arg(long)]
    check: Option<usize>,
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
    /// `--preset`, or the paper's.
    fn preset(&self) -> Preset {
        self.preset_arg.unwrap_or(Preset::Paper)
    }

    /// The named method; else the spectral method when only its own options are given
    /// (`--patches`, `--layers`, `--threshold`, `--alpha`, `--preset auto`), else the
    /// recommended one (surface) where one method is needed.
    fn method(&self) -> Method {
        let spectral_only = self.patches.is_some()
            || self.layers.is_some()
            || self.threshold.is_some()
            || self.alpha.is_some()
            || self.preset_arg.is_some();
        self.method.unwrap_or(if spectral_only {
            Method::Spectral
        } else {
            Method::RECOMMENDED
        })
    }

    /// Check bits: `--check`, else `verdict::DEFAULT_CHECK_BITS`.
    fn check(&self) -> usize {
        self.check
            .unwrap_or(spectralmark::verdict::DEFAULT_CHECK_BITS)
    }

    /// True when nothing names a method or sets one's parameters: the library then chooses
    /// (embed) or tries every method (detect).
    fn library_chooses(&self) -> bool {
        self.method.is_none()
            && self.check.is_none()
            && self.preset_arg.is_none()
            && self.patches.is_none()
            && self.layers.is_none()
            && self.strength.is_none()
            && self.threshold.is_none()
            && self.alpha.is_none()
    }

    /// True when a method is named and nothing else about it is set: it is then read at the
    /// defaults' readings (`key_only_plan`, its coarse-mesh levels included).
    fn only_names_the_method(&self) -> bool {
        self.method.is_some()
            && Self {
                method: None,
                ..self.clone()
            }
            .library_chooses()
    }

    /// Refuses combinations the automatic preset has no meaning for.
    fn check_preset(&self) -> Result<(), Fail> {
        if self.check() > spectralmark::verdict::MAX_CHECK_BITS {
            return Err(Fail {
                code: 2,
                msg: format!(
                    "--check must be at most {}",
                    spectralmark::verdict::MAX_CHECK_BITS
                ),
            });
        }
        if self.preset() != Preset::Auto {
            return Ok(());
        }
        if self.method().info().auto_preset != AutoPreset::Ladder {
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
        match self.preset() {
            Preset::Paper => p,
            Preset::Auto => p.at_auto_level(Params::auto_level_for(vertices)),
        }
    }

    /// The paper-preset parameters for a payload of `bits` bits: M =
    /// `carriers_for(bits, 32)` (64, 80 or 96) with the default check bits, M = bits + c with
    /// `--check c`.
    fn params(&self, bits: usize) -> Params {
        let c = self.check();
        let mut p = Params {
            check_bits: c,
            // Explicit check bits keep the layout without padding (M = payload + c), as before
            // issue 21; the default's carriers are the few key-only detection tries.
            bits: match self.check {
                Some(_) => bits + c,
                None => spectralmark::carriers_for(bits, c),
            },
            ..Params::for_method(self.method())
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
            MethodParams::SurfaceSync(s) => s.margin = self.strength.unwrap_or(s.margin),
            // Cho's α stays the paper's comparison preset.
            _ => {}
        }
        p.with_room()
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
    /// Embed a 64-bit payload into the bundled Stanford bunny with the defaults, read it back
    /// blindly with only the key, and show what a few attacks leave of it, beside the paper's
    /// method.
    Demo {
        /// Mesh to use instead of the bundled bunny.
        #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/data/meshes/bunny.obj"))]
        mesh: String,
        /// Where to write the watermarked mesh.
        #[arg(long, default_value = "bunny-marked.obj")]
        output: String,
    },
    /// Watermark IN and write OUT (only vertex positions change; formats by extension:
    /// .obj .ply .off .stl). With --batch MANIFEST: every row of the manifest instead.
    Embed {
        #[arg(required_unless_present = "batch")]
        input: Option<String>,
        #[arg(required_unless_present = "batch")]
        output: Option<String>,
        #[arg(long, required_unless_present = "batch")]
        key: Option<String>,
        /// Batch mode: embed every row of MANIFEST (CSV with the header input,output,key,payload,
        /// or .jsonl with those fields; relative paths from the manifest's directory), files in
        /// parallel, with the library's choice of method; one JSON line per row in --report.
        /// See docs/cli.md, "Batch mode".
        #[arg(long, value_name = "MANIFEST", conflicts_with_all = ["input", "output", "key", "payload", "message", "segmentation_out", "distortion_out", "max_msdm2"])]
        batch: Option<String>,
        /// With --batch: the JSON-lines report (default stdout). An existing report is read
        /// first: rows already done with the same inputs are skipped, so that an interrupted
        /// batch goes on where it stopped.
        #[arg(long, value_name = "FILE")]
        report: Option<String>,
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
        /// Perceptual budget: the library's choice of method at the strongest strength (at most
        /// its default) whose output stays within this MSDM2 of the input (Lavoué 2011: 0 for
        /// no change, towards 1 very visible) and still reads back; fails, writing nothing,
        /// when no strength does. Not with a named method or parameters.
        #[arg(long, value_name = "X")]
        max_msdm2: Option<f64>,
        #[command(flatten)]
        method: MethodArgs,
    },
    /// Read the watermark of IN blindly. With --batch MANIFEST: every row of the manifest.
    Detect {
        #[arg(required_unless_present = "batch")]
        input: Option<String>,
        #[arg(long, required_unless_present = "batch")]
        key: Option<String>,
        /// Batch mode: detect in every row of MANIFEST (CSV with the header input,key, or
        /// .jsonl), key-only (every method), files in parallel; one JSON line per row in
        /// --report. See docs/cli.md, "Batch mode".
        #[arg(long, value_name = "MANIFEST", conflicts_with_all = ["input", "key", "bits", "expect", "message", "json"])]
        batch: Option<String>,
        /// With --batch: the JSON-lines report (default stdout); rows already done there with
        /// the same inputs are skipped.
        #[arg(long, value_name = "FILE")]
        report: Option<String>,
        /// With --batch: try each key of FILE (one per line) on every file, and report which
        /// found a mark (fingerprinting); the manifest's key column is then optional.
        #[arg(long, value_name = "FILE")]
        keys: Option<String>,
        /// Payload bits, when known (with check bits: only the carriers holding that many are
        /// read; in raw mode, default 64, exactly that many). Without it every payload length
        /// of up to 64 bits is tried.
        #[arg(long)]
        bits: Option<usize>,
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
        /// Run nothing: redraw the SVG plots into --out from this results.json.
        #[arg(long, value_name = "RESULTS_JSON", conflicts_with_all = ["reuse", "quick"])]
        replot: Option<String>,
    },
    /// A PNG of an original mesh, the marked mesh and their difference (displacement along the
    /// normal), zoomed on the original's smoothest region and shaded with a specular highlight.
    Picture {
        original: String,
        /// The marked mesh: the original's vertices in the same order.
        marked: String,
        #[arg(short, long)]
        out: String,
        /// Pixels of each panel's side.
        #[arg(long, default_value_t = picture::PANEL)]
        size: usize,
        /// How much closer than the whole mesh the camera frames the smoothest region.
        #[arg(long, default_value_t = picture::ZOOM)]
        zoom: f64,
        /// What to call the mark in the middle label.
        #[arg(long, default_value = "marked")]
        label: String,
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
        let d = c.to_digit(16).ok_or_else(|| {
            format!(
                "the payload '{hex}' is not hex ('{c}' is not a hex digit; hex digits are \
                     0-9 and a-f)"
            )
        })?;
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

/// The detect command that reads back a mark embedded with these options and a payload of
/// `payload_bits` bits. Key-only detection tries the payload lengths the defaults' carrier
/// counts hold (up to 64 bits); a longer payload, or explicit check bits, needs its length.
fn detect_command(method: &MethodArgs, payload_bits: usize) -> String {
    let defaults = method.library_chooses() || method.only_names_the_method();
    let longest = spectralmark::MAX_KEY_ONLY_PAYLOAD_BITS;
    let bits = if !defaults || payload_bits > longest {
        format!(" --bits {payload_bits}")
    } else {
        String::new()
    };
    if defaults {
        let why = if bits.is_empty() {
            ""
        } else {
            " (a payload over 64 bits is found only with its length)"
        };
        format!("`spectralmark detect FILE --key KEY{bits}`{why}")
    } else {
        format!("`spectralmark detect FILE --key KEY{bits}` and the same method options")
    }
}

/// Whether the bits are two or more whole bytes, each printable ASCII (space to '~').
fn is_printable_text(bits: &[bool]) -> bool {
    bits.len() >= 16
        && bits.len() % 8 == 0
        && bits.chunks(8).all(|c| {
            let b = c.iter().fold(0u8, |a, &b| (a << 1) | b as u8);
            (0x20..=0x7e).contains(&b)
        })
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

/// Reads a mesh file; every caller then builds its `Mesh`, which validates it (issue 24:
/// validating here too built the adjacency of a 2.2M-vertex scan twice, 1.7 s each).
fn load(path: &str) -> Result<formats::MeshFile, Fail> {
    formats::read(path).map_err(fail(INPUT))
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
            max_msdm2,
            batch,
            report,
            method,
        } => {
            if let Some(manifest) = batch {
                return batch_mode(true, &manifest, report.as_deref(), None, &method, quiet);
            }
            batch_only(&[("--report", report.is_some())])?;
            let (input, output, key) = (
                input.expect("clap requires IN"),
                output.expect("clap requires OUT"),
                key.expect("clap requires --key"),
            );
            let bits = match (&payload, &message) {
                (_, Some(m)) => message_to_bits(m),
                (Some(h), None) => hex_to_bits(h)
                    .map_err(|e| format!("{e}: for a text payload use --message"))
                    .map_err(fail(2))?,
                (None, None) => hex_to_bits("5a17c0de2026beef").expect("valid"),
            };
            formats::Kind::of(&output).map_err(fail(2))?;
            method.check_preset()?;
            if let Some(x) = max_msdm2 {
                if !method.library_chooses() {
                    return Err(fail(2)(
                        "--max-msdm2 sets the strength of the library's choice of method; it takes no --method or method parameters".into(),
                    ));
                }
                if !(x.is_finite() && x > 0.0) {
                    return Err(fail(2)(format!(
                        "--max-msdm2 must be a number > 0, not {x}"
                    )));
                }
            }
            catch_sigint();
            progress.step("reading");
            let file = load(&input)?;
            if formats::Kind::of(&output).ok() == Some(file.kind) {
                file.rewritable()
                    .map_err(|e| format!("{input}: {e}"))
                    .map_err(fail(INPUT))?;
            }
            let mesh = Mesh::new(&file.positions, &file.triangles).map_err(lib(&input))?;
            if !quiet {
                for note in topology_notes(&mesh) {
                    eprintln!("note: {input}: {note}");
                }
                for warning in frame_warnings(&mesh) {
                    eprintln!("warning: {input}: {warning}");
                }
            }
            progress.step("embedding");
            let cb = |p: &spectralmark::Progress| progress.report("embed", p);
            let ctl = spectralmark::Control::new(&cb);
            // Without a named method the library chooses, verifies the output reads back, and
            // says what it passed over; a named method is used as asked.
            let mut reached: Option<(f64, f64)> = None;
            // The library's choices come with their robustness check (and the strength it
            // led to); the others are checked after writing, below.
            let mut checked: Option<(Vec<spectralmark::MildRead>, f64)> = None;
            let chosen = if let Some(x) = max_msdm2 {
                spectralmark::budget::embed_within_msdm2(&mesh, key.as_bytes(), &bits, x, &ctl).map(
                    |r| {
                        reached = Some((r.msdm2, r.strength));
                        (r.embedding, r.params, Vec::new())
                    },
                )
            } else if method.library_chooses() || method.only_names_the_method() {
                // The named method at its defaults, with its coarse-mesh levels.
                let methods = if method.library_chooses() {
                    spectralmark::methods::PREFERENCE.to_vec()
                } else {
                    vec![method.method()]
                };
                spectralmark::embed_choosing(&mesh, key.as_bytes(), &bits, &methods, &ctl).map(
                    |r| {
                        checked = Some((r.robustness, r.strength));
                        (r.embedding, r.params, r.passed_over)
                    },
                )
            } else {
                let params = method.params_for(bits.len(), mesh.vertex_count());
                spectralmark::embed_with(&mesh, key.as_bytes(), &bits, &params, &ctl)
                    .map(|e| (e, params, Vec::new()))
            };
            progress.done();
            let (out, params, passed_over) = chosen.map_err(|e| {
                if method.library_chooses() || method.only_names_the_method() {
                    let who = if method.library_chooses() {
                        "by any method".to_string()
                    } else {
                        format!("by the {} method", method.method())
                    };
                    chosen_cannot_carry(&input, &who, &e, bits.len())
                        .unwrap_or_else(|| lib(&input)(e))
                } else {
                    lib(&input)(e)
                }
            })?;
            // Written only after a successful embedding, and not once Ctrl-C was pressed.
            not_interrupted()?;
            // A file that stores positions with less precision (a quantised glTF) re-encodes
            // the moved positions: that is an attack the mark must survive. Read back from the
            // positions the file will hold, with the embedding's parameters, before writing.
            let reencoded = match file.reencoding() {
                None => None,
                Some(words) => {
                    progress.step("reading back the re-encoded positions");
                    let (held, clamped) = file.as_written(&out.positions).map_err(fail(OTHER))?;
                    let m2 = Mesh::new(&held, &file.triangles).map_err(lib(&output))?;
                    let d =
                        spectralmark::detect(&m2, key.as_bytes(), &params).map_err(lib(&output))?;
                    let wrong = d
                        .payload()
                        .iter()
                        .zip(&bits)
                        .filter(|(a, b)| a != b)
                        .count()
                        + d.payload().len().abs_diff(bits.len());
                    let checked =
                        params.check_bits == 0 || d.verdict == spectralmark::Verdict::Found;
                    let clamp_words = if clamped > 0 {
                        format!(", {clamped} moved positions clamped to their integer range")
                    } else {
                        String::new()
                    };
                    if wrong > 0 || !checked {
                        return Err(Fail {
                            code: CAPACITY,
                            msg: format!(
                                "{input}: the mark does not survive the file's own re-encoding ({words}): read back from the re-encoded positions, {wrong} of {} payload bits wrong{}, smallest margin {:.3} (embedded: {:.3}){clamp_words}; nothing written (write another format, e.g. .ply, or dequantise the file first)",
                                bits.len(),
                                if checked {
                                    ""
                                } else {
                                    ", check value not matched"
                                },
                                d.min_margin,
                                out.report.min_margin
                            ),
                        });
                    }
                    Some(format!(
                        "re-encoding: {words}; the mark read back from the re-encoded positions with 0 of {} payload bits wrong, smallest margin {:.3} (embedded: {:.3}){clamp_words}",
                        bits.len(),
                        d.min_margin,
                        out.report.min_margin
                    ))
                }
            };
            progress.step("writing");
            file.write(&output, &out.positions).map_err(fail(OTHER))?;
            if let (Some(words), false) = (&reencoded, quiet) {
                eprintln!("{words}");
            }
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
                for (p, why) in &passed_over {
                    // The library's choice, not a parameter the user gave: its reason alone.
                    let why = match why {
                        spectralmark::Error::InvalidParameter(m) => m.to_string(),
                        e => e.to_string(),
                    };
                    eprintln!(
                        "note: {} {}cannot carry the payload on this mesh ({why}); trying the next choice",
                        p.method.method(),
                        describe_variant(p)
                    );
                }
                eprintln!(
                    "method {}{}: {} payload bits{}",
                    params.method.method(),
                    if method.library_chooses() {
                        " (chosen by the library)"
                    } else {
                        ""
                    },
                    bits.len(),
                    if params.check_bits > 0 {
                        format!(
                            ", {} check bits and {} zero bits of padding in {} carriers; read it back with {}",
                            params.check_bits,
                            params.bits - params.check_bits - bits.len(),
                            params.bits,
                            detect_command(&method, bits.len())
                        ) + if params.method.method() != Method::SurfaceSync {
                            if method.library_chooses() {
                                "; a cropped copy, or one part of the mesh, is not read: surface-sync, the default that reads them, cannot carry this payload on this mesh (above)"
                            } else {
                                "; a cropped copy, or one part of the mesh, is not read: for a file that may be cut, embed with the defaults (surface-sync)"
                            }
                        } else if mesh.vertex_count() < spectralmark::USER_LEVEL_BELOW_VERTICES {
                            "; a cropped copy, or one part of the mesh, is searched for with the key alone, but below 10,000 vertices the search may miss it (measured: a 6,000-vertex mesh, crops found for 1 key of 2)"
                        } else {
                            "; a cropped copy, or one part of the mesh, is read too (the key alone searches an open mesh for the original's frame: seconds)"
                        }
                    } else {
                        " in raw mode (no check value: detection can only report the bits, unverified)".to_string()
                    }
                );
                if let (Some((m, s)), Some(x)) = (reached, max_msdm2) {
                    let masked = params.as_surface().is_some_and(|sp| sp.masking > 0.0);
                    eprintln!(
                        "MSDM2 {m:.4} (budget {x}) at {:.1} % of the method's default strength{}",
                        100.0 * s,
                        if masked {
                            ", its moves masked by the surface's roughness (smooth regions move least)"
                        } else {
                            ""
                        }
                    );
                }
                if method.preset() == Preset::Auto {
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
                    "embedded {} carriers into {} of {} usable carriers; smallest margin {:.3} after {} round(s){}",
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
                let strengthened = checked.is_some();
                let reads = match checked {
                    Some((reads, strength)) => {
                        if strength > 1.0 {
                            eprintln!(
                                "note: at the method's default strength the mark did not survive every edit of the check on this mesh; embedded at {strength} times it"
                            );
                        }
                        reads
                    }
                    None if mesh.vertex_count() <= spectralmark::ROBUSTNESS_CHECK_MAX_VERTICES => {
                        spectralmark::robustness_reads(
                            &mesh,
                            &out.positions,
                            key.as_bytes(),
                            &params,
                            &bits,
                            &spectralmark::Control::new(&|_: &spectralmark::Progress| {
                                !SIGINT_SEEN.load(std::sync::atomic::Ordering::SeqCst)
                            }),
                        )
                        .unwrap_or_default()
                    }
                    None => Vec::new(),
                };
                if reads.is_empty() {
                    eprintln!(
                        "robustness check skipped (more than {} vertices)",
                        spectralmark::ROBUSTNESS_CHECK_MAX_VERTICES
                    );
                } else {
                    let cell = |r: &spectralmark::MildRead| {
                        format!(
                            "{} {}/{} bits wrong{}",
                            r.edit,
                            r.wrong,
                            params.bits,
                            if r.found || params.check_bits == 0 {
                                ""
                            } else {
                                " (not found)"
                            }
                        )
                    };
                    let (mild, user): (Vec<_>, Vec<_>) = reads
                        .iter()
                        .partition(|r| spectralmark::MILD_EDITS.contains(&r.edit));
                    let list = |v: &[&spectralmark::MildRead]| {
                        v.iter().map(|r| cell(r)).collect::<Vec<_>>().join(", ")
                    };
                    eprintln!(
                        "robustness check (the output after edits, read with the key): mild: {}{}",
                        list(&mild),
                        if user.is_empty() {
                            String::new()
                        } else {
                            format!("; at the levels users meet: {}", list(&user))
                        }
                    );
                    let lost: Vec<&str> =
                        user.iter().filter(|r| !r.found).map(|r| r.edit).collect();
                    if mild.iter().all(|r| r.found) && !lost.is_empty() && params.check_bits > 0 {
                        eprintln!(
                            "warning: on this mesh ({} vertices for {} carriers, about {} each) the mark survives the mild edits but not {}{}{}",
                            mesh.vertex_count(),
                            params.bits,
                            mesh.vertex_count() / params.bits,
                            lost.join(", "),
                            match (
                                strengthened,
                                mesh.vertex_count() < spectralmark::USER_LEVEL_BELOW_VERTICES
                            ) {
                                (true, true) => format!(
                                    ", at any strength up to {} times the default",
                                    spectralmark::ROBUST_STRENGTHS
                                        [spectralmark::ROBUST_STRENGTHS.len() - 1]
                                ),
                                (true, false) => format!(
                                    " (from {} vertices up the defaults keep the default strength's distortion for these edits)",
                                    spectralmark::USER_LEVEL_BELOW_VERTICES
                                ),
                                _ => String::new(),
                            },
                            if params.bits > spectralmark::CARRIER_COUNTS[0] {
                                "; a payload of at most 32 bits goes into 64 carriers, which survive more"
                            } else {
                                ""
                            }
                        );
                    }
                    if mild.iter().any(|r| !r.found) {
                        if let Some((_, strength)) = reached.filter(|r| r.1 < 1.0) {
                            eprintln!(
                                "warning: the mark does not survive every mild edit above at {:.1} % of the default strength; a larger --max-msdm2 survives more",
                                100.0 * strength
                            );
                        } else if method.library_chooses()
                            || params.method.method() == spectralmark::Method::RECOMMENDED
                        {
                            eprintln!(
                                "warning: the mark does not survive every mild edit above on this mesh ({} vertices for {} carriers, about {} each){}",
                                mesh.vertex_count(),
                                params.bits,
                                mesh.vertex_count() / params.bits,
                                if params.bits > spectralmark::CARRIER_COUNTS[0] {
                                    "; a payload of at most 32 bits goes into 64 carriers, which survive more"
                                } else {
                                    ""
                                }
                            );
                        } else {
                            eprintln!(
                                "warning: the {} method's mark does not survive every mild edit above on this mesh; the library's choice (no --method) is the most robust",
                                params.method.method()
                            );
                        }
                    }
                }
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
            batch,
            report,
            keys,
            method,
        } => {
            if let Some(manifest) = batch {
                return batch_mode(
                    false,
                    &manifest,
                    report.as_deref(),
                    keys.as_deref(),
                    &method,
                    quiet,
                );
            }
            batch_only(&[("--report", report.is_some()), ("--keys", keys.is_some())])?;
            let (input, key) = (
                input.expect("clap requires IN"),
                key.expect("clap requires --key"),
            );
            let expect = expect
                .map(|h| hex_to_bits(&h))
                .transpose()
                .map_err(fail(2))?;
            let bits = expect.as_ref().map(Vec::len).or(bits);
            method.check_preset()?;
            catch_sigint();
            progress.step("reading");
            let file = load(&input)?;
            let mesh = Mesh::new(&file.positions, &file.triangles).map_err(lib(&input))?;
            progress.step("detecting");
            let cb = |p: &spectralmark::Progress| progress.report("detect", p);
            let ctl = spectralmark::Control::new(&cb);
            let c = method.check();
            // The readings: with only the key, every method at every carrier count; a named
            // method at each carrier count, or at the one a known payload length takes; raw
            // mode and the automatic preset one reading of M bits.
            let res = if method.library_chooses() && bits.is_none() {
                spectralmark::detect_any(&mesh, key.as_bytes(), &ctl)
            } else if method.preset() == Preset::Auto {
                let base = method.params(bits.unwrap_or(64));
                spectralmark::detect_auto_with(&mesh, key.as_bytes(), &base, &ctl).map(
                    |(detection, params)| spectralmark::KeyOnly {
                        detection,
                        params,
                        readings: 1,
                    },
                )
            } else {
                let plan: Vec<Params> = match bits {
                    Some(b) => vec![method.params(b)],
                    None if c == 0 => vec![method.params(64)],
                    None => {
                        // The default's carrier counts, and with explicit check bits also the
                        // 64-bit payload's M = 64 + c.
                        let mut plan: Vec<Params> = spectralmark::CARRIER_COUNTS
                            .iter()
                            .map(|&m| Params {
                                bits: m,
                                ..method.params(m - c)
                            })
                            .collect();
                        if method.check.is_some()
                            && !spectralmark::CARRIER_COUNTS.contains(&(64 + c))
                        {
                            plan.push(method.params(64));
                        }
                        plan
                    }
                };
                // A method named without parameters of its own (or none named, with --bits):
                // the key-only plan's readings of it, its coarse-mesh levels included, at the
                // carriers of --bits if given.
                let defaults_of = |m: Option<Method>| {
                    spectralmark::key_only_plan_of(bits)
                        .into_iter()
                        .filter(|p| m.is_none_or(|m| p.method.method() == m))
                        .collect::<Vec<Params>>()
                };
                let mut plan: Vec<Params> = if method.library_chooses() {
                    defaults_of(None)
                } else if method.only_names_the_method() {
                    defaults_of(method.method)
                } else {
                    plan
                };
                // surface-sync named: every carrier count in the suspect's own frame first
                // (a whole copy), then the search for a cropped copy's frame, on closed meshes
                // too: the key-only plan's search of open meshes, which reads every count at
                // once (or the one told with --bits), made on every mesh.
                if method.method == Some(Method::SurfaceSync) {
                    use spectralmark::SyncSearch;
                    for p in &mut plan {
                        if let MethodParams::SurfaceSync(s) = &mut p.method
                            && s.search == SyncSearch::WhenOpen
                        {
                            s.search = SyncSearch::Always;
                        }
                    }
                }
                spectralmark::detect_plan(&mesh, key.as_bytes(), &plan, &ctl)
            };
            progress.done();
            let ko = res.map_err(lib(&input))?;
            not_interrupted()?;
            let (d, params) = (&ko.detection, ko.params);
            let sp = method.patch_layout(&params);
            let level = match method.preset() {
                Preset::Paper => None,
                Preset::Auto => Some(auto_level(&sp)),
            };
            let payload = d.payload();
            let errors = expect.as_ref().map(|e| bit_errors(e, payload));
            let found = d.verdict == spectralmark::Verdict::Found;
            let raw = params.check_bits == 0;
            let hex = bits_to_hex(payload);
            let (k0, k1) = params.method.counts(&d.ratios);
            let name = params.method.method();
            let check = match d.check {
                None => "null".to_string(),
                Some(ok) => ok.to_string(),
            };
            if json {
                let ratios: Vec<String> = d.ratios.iter().map(|r| format!("{r:?}")).collect();
                let mut s = format!(
                    "{{\"verdict\":\"{}\",\"found\":{found},\"method\":\"{name}\",\"readings\":{},\"p_false\":{:?},\"score\":{:?},\"p_score\":{:?},\"check\":{check},\"check_bits\":{},\"carriers\":{},\"payload\":\"{hex}\",\"bits\":{},\"carriers_near_0\":{k0},\"carriers_near_1\":{k1},\"ratios\":[{}],\"min_margin\":{:?}",
                    if found {
                        "found"
                    } else if raw {
                        "unverified"
                    } else {
                        "not found"
                    },
                    ko.readings,
                    d.p_false,
                    d.score,
                    d.p_score,
                    params.check_bits,
                    params.bits,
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
                if found {
                    println!(
                        "watermark found: this key's mark, method {name}, {} payload bits",
                        payload.len()
                    );
                    println!("payload {hex}");
                    println!(
                        "p_false {:.1e}: the chance that a mesh without this key's mark is reported found ({} reading{} tried, each verified by a {}-bit check value{})",
                        d.p_false,
                        ko.readings,
                        if ko.readings == 1 { "" } else { "s" },
                        params.check_bits,
                        if method.method == Some(Method::SurfaceSync)
                            || (method.library_chooses()
                                && spectralmark::SyncSearch::WhenOpen.runs_on(&mesh))
                        {
                            "; each search reads up to 4 hypotheses of the original's frame and 686 rotations near them, at each carrier count, all counted"
                        } else {
                            ""
                        }
                    );
                } else if raw {
                    println!(
                        "raw mode (--check 0): {} bits read, unverified",
                        payload.len()
                    );
                    println!("bits {hex}");
                    println!(
                        "without a check value nothing tells this key's bits from another key's or from bits an attack flipped; embed with check bits (the default) to get a verdict"
                    );
                } else {
                    println!("no watermark of this key found");
                    // The key-only readings this mesh got: the search of open meshes among them
                    // when it is open.
                    // With --bits, the readings of that length only (what was tried).
                    let applied = if method.library_chooses() {
                        // The search of open meshes only on an open one.
                        let open = spectralmark::SyncSearch::WhenOpen.runs_on(&mesh);
                        spectralmark::key_only_plan_of(bits)
                            .into_iter()
                            .filter(|p| {
                                open || !matches!(p.method, MethodParams::SurfaceSync(s) if s.search == spectralmark::SyncSearch::WhenOpen)
                            })
                            .collect()
                    } else {
                        vec![]
                    };
                    let searched_open = applied.iter().any(|p| {
                        matches!(p.method, MethodParams::SurfaceSync(s) if s.search == spectralmark::SyncSearch::WhenOpen)
                    });
                    println!(
                        "tried {} reading{} ({}), none passed its {}-bit check value",
                        ko.readings,
                        if ko.readings == 1 { "" } else { "s" },
                        if method.library_chooses() {
                            describe_plan(&applied)
                        } else {
                            format!("method {name}")
                        },
                        params.check_bits
                    );
                    println!(
                        "best guess (unreliable, {name}, {} carriers) {hex}",
                        params.bits
                    );
                    if method.library_chooses() {
                        if searched_open {
                            println!(
                                "this open mesh (a cropped copy, one part of a mesh) was searched for a surface-sync mark of every payload length up to 64 bits. The other methods' marks, the default's (surface) among them, are not read from a cropped copy: if this file was cut from a mesh marked with the defaults, this answer says nothing about it"
                            );
                        } else {
                            println!(
                                "this mesh is closed, so it was not searched for a cropped copy's frame: a closed part of a marked mesh (or a cut copy whose holes were filled) is searched for with --method surface-sync (a search per carrier count, 5-20 s each on 35-50k vertices)"
                            );
                        }
                    }
                    if bits.is_none()
                        && (method.library_chooses() || method.only_names_the_method())
                    {
                        println!(
                            "a payload of more than 64 bits (a --message of more than 8 bytes) is read only with its length: --bits L"
                        );
                    }
                }
                // A found payload whose bytes are all printable ASCII was, almost surely, a
                // text given with `embed --message` (8 random bytes are all printable with
                // probability (95/256)^8 = 4e-4): say so without a flag the user must know.
                if message || (found && is_printable_text(payload)) {
                    println!(
                        "message {:?}{}",
                        bits_to_message(payload),
                        if found { "" } else { " (unverified)" }
                    );
                }
                println!("{}", explain(&params, d, k0, k1));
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
                    msg: if raw {
                        "raw mode: bits read, unverified (not a verdict)".into()
                    } else {
                        "no watermark of this key found".into()
                    },
                });
            }
            Ok(())
        }
        Command::Inspect { input, key, method } => inspect(&input, key.as_deref(), &method),
        Command::Picture {
            original,
            marked,
            out,
            size,
            zoom,
            label,
        } => {
            if !(16..=4096).contains(&size) || !(1.0..=100.0).contains(&zoom) {
                return Err(Fail {
                    code: 2,
                    msg: "--size must be 16 to 4096 pixels and --zoom 1 to 100".into(),
                });
            }
            let a = formats::read(&original).map_err(fail(INPUT))?;
            let b = formats::read(&marked).map_err(fail(INPUT))?;
            let img = picture::triple(
                &a.positions,
                &a.triangles,
                &b.positions,
                &b.triangles,
                &label,
                size,
                zoom,
            )
            .map_err(|e| Fail {
                code: INPUT,
                msg: format!("{marked}: {e}"),
            })?;
            img.write_png(&out).map_err(fail(OTHER))
        }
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
            replot,
        } => {
            if let Some(file) = replot {
                return bench::replot(&file, &out).map_err(fail(INPUT));
            }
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

/// Refuses the options of batch mode without `--batch`.
fn batch_only(given: &[(&str, bool)]) -> Result<(), Fail> {
    match given.iter().find(|(_, g)| *g) {
        Some((name, _)) => Err(Fail {
            code: 2,
            msg: format!("{name} is for batch mode (--batch MANIFEST)"),
        }),
        None => Ok(()),
    }
}

/// `--batch`: the library's defaults only (a named method or its parameters are refused).
fn batch_mode(
    embed: bool,
    manifest: &str,
    report: Option<&str>,
    keys: Option<&str>,
    method: &MethodArgs,
    quiet: bool,
) -> Result<(), Fail> {
    if !method.library_chooses() {
        return Err(Fail {
            code: 2,
            msg: "--batch uses the defaults (the library chooses the method; detection with only the key): --method, --check and the method's parameters do not apply".into(),
        });
    }
    batch::run(embed, manifest, report, keys, quiet)
}

/// The level of a method's parameters that embedding without a named method passed over, in
/// words ("at wavelength 0.03 ").
fn describe_variant(p: &Params) -> String {
    match p.as_surface() {
        Some(sp) => format!("at wavelength {} ", sp.wavelength),
        None => String::new(),
    }
}

/// What a reading's soft values say, in the method's own terms.
fn explain(params: &Params, d: &spectralmark::Detection, k0: usize, k1: usize) -> String {
    let n = d.ratios.len();
    match params.method.method() {
        Method::Spectral => format!(
            "score {:.3}: {k0} of {n} carrier patches with λ1/λ3 near 1 where embedding puts a 0, {k1} near K (an unmarked mesh scores this high with p = {:.1e}; this says a patch-spectrum mark is present, not whose)",
            d.score, d.p_score
        ),
        Method::Surface => format!(
            "score {:.2}: the {n} regions' correlations with this key's patterns, each over 16 public decoys' (about 1.2 without this key's mark; a mesh without it scores this high with p = {:.1e}{}); {k1} beyond half the margin positively (bit 1), {k0} negatively (bit 0), {} nearer 0",
            d.score,
            d.p_score,
            if d.verdict == spectralmark::Verdict::Found && d.p_score > 1e-3 {
                "; on this mesh the score does not tell a mark from none, the check value does"
            } else {
                ""
            },
            n - k0 - k1
        ),
        // The decoy score's tail is calibrated for the surface method's regions, not for
        // bits spread over the whole surface: only the check value is stated.
        Method::SurfaceSync => format!(
            "score {:.2}: the {n} bits' correlations with this key's waves over the whole surface, each over 128 public waves' (near 1 without this key's mark); {k1} beyond half the margin positively (bit 1), {k0} negatively (bit 0), {} nearer 0; the check value decides",
            d.score,
            n - k0 - k1
        ),
        _ => format!(
            "{n} histogram bins: {k1} with the statistic clearly above its reference (bit 1), {k0} clearly below (bit 0), {} near it",
            n - k0 - k1
        ),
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

/// The readings of a key-only plan in words: each method with its carrier counts and, where
/// it reads several variants at one count (the surface method's wavelengths), how many.
fn describe_plan(plan: &[spectralmark::Params]) -> String {
    let mut parts: Vec<(String, Vec<usize>, usize)> = Vec::new();
    for p in plan {
        let m = match p.method {
            MethodParams::SurfaceSync(s) if s.search != spectralmark::SyncSearch::Never => {
                "surface-sync's search for a cropped copy's frame".to_string()
            }
            _ => p.method.method().name().to_string(),
        };
        match parts.iter_mut().find(|(q, _, _)| *q == m) {
            Some((_, counts, n)) => {
                *n += 1;
                if !counts.contains(&p.bits) {
                    counts.push(p.bits);
                }
            }
            None => parts.push((m, vec![p.bits], 1)),
        }
    }
    parts
        .iter()
        .map(|(m, counts, n)| {
            let list: Vec<String> = counts.iter().map(|c| c.to_string()).collect();
            let list = match list.split_last() {
                Some((last, rest)) if !rest.is_empty() => {
                    format!("{} and {last}", rest.join(", "))
                }
                _ => list.join(""),
            };
            let per = n / counts.len();
            format!(
                "{m} at {list} carriers{}",
                if per > 1 {
                    format!(", {per} readings each")
                } else {
                    String::new()
                }
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// When the library chose among its methods (no method parameters given) and none could
/// carry the payload: the error in the user's terms, with the longest payload some choice
/// might carry (a smaller carrier count of `CARRIER_COUNTS` within the capacity found),
/// instead of the last choice's "these parameters" and a hint at options the user did not
/// give. `None` for other errors.
fn chosen_cannot_carry(path: &str, who: &str, e: &Error, payload_bits: usize) -> Option<Fail> {
    let check = spectralmark::verdict::DEFAULT_CHECK_BITS;
    let needed = spectralmark::carriers_for(payload_bits, check);
    let why = match e {
        Error::Capacity { available, .. } => {
            // Each choice's capacity was measured at the carrier count it needed; a shorter
            // payload needs fewer carriers, which may fit (their capacity was not measured).
            let shorter = spectralmark::CARRIER_COUNTS
                .iter()
                .filter(|&&m| m < needed && m <= *available)
                .max();
            format!(
                "the mesh can carry at most {available} carriers {who}, but a {payload_bits}-bit payload with its {check} check bits needs {needed}; {}",
                match shorter {
                    Some(&m) => format!(
                        "a shorter payload may fit: up to {} bits in {m} carriers (--payload)",
                        m - check
                    ),
                    None => format!(
                        "the defaults need at least {} carriers",
                        spectralmark::CARRIER_COUNTS[0]
                    ),
                }
            )
        }
        Error::TooFewVertices { vertices, required } => format!(
            "the mesh has {vertices} vertices, too few for a {payload_bits}-bit payload {who}: its {needed} carriers with {check} check bits need at least {required}; use a shorter payload (--payload) or a finer mesh"
        ),
        _ => return None,
    };
    Some(Fail {
        code: CAPACITY,
        msg: format!("{path}: {why}"),
    })
}

/// What embedding should tell a user about the frame before it marks (issue 27): an object
/// nearly round about one axis (a vase, a bottle, a wheel) has two axes of nearly equal
/// second moments, which no sign rule or candidate set fixes within their plane; every
/// method places its mark by them. Measured on a vase (`symmetric::revolution`, 32k vertices,
/// 5 keys, tests/symmetric_defaults.rs `revolution_table`): read back unattacked 5 of 5,
/// found after noise 0.1 %, quantisation 9 bits or smoothing 5 iterations 0 of 15.
fn frame_warnings(mesh: &Mesh) -> Vec<String> {
    let Ok(f) = spectralmark::frame(mesh) else {
        return Vec::new();
    };
    f.nearly_equal_axes()
        .into_iter()
        .map(|(i, j, r)| {
                format!(
                    "the object is nearly round about one axis (second moments δ{}/δ{} = {r:.4}): its axes w{} and w{} are ill-defined, so the mark will read back from this exact file but is likely lost to any edit (noise, re-quantisation, smoothing); spectralmark cannot yet mark such objects robustly",
                    j + 1,
                    i + 1,
                    i + 1,
                    j + 1
                )
        })
        .collect()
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
    for (i, j, r) in f.nearly_equal_axes() {
        println!(
            "axes w{} w{}  nearly equal second moments (δ{}/δ{} = {r:.4}): the object is nearly round in that plane, the two axes are ill-defined there, and a mark placed by them is likely lost to any edit (measured on a vase: 0 of 15 mild attacks survived)",
            i + 1,
            j + 1,
            j + 1,
            i + 1
        );
    }
    // What embedding with the defaults would start from (issue 21).
    let m48 = spectralmark::carriers_for(48, spectralmark::verdict::DEFAULT_CHECK_BITS);
    match spectralmark::methods::surface::coarse_level_for(&mesh, m48) {
        Some(k) => println!(
            "default     the surface method at wavelength {} (ladder level {k}) for a 48-bit payload in {m48} carriers{}",
            spectralmark::methods::surface::WAVELENGTH_LADDER[k],
            if k > 0 {
                ": the mesh is too coarse for the default wavelength"
            } else {
                ""
            }
        ),
        None => println!(
            "default     the surface method cannot take {m48} carriers here (too few vertices or too coarse): embedding falls back to the next method that can"
        ),
    }
    // The segmentation alone: one carrier, no check bits, so that any capacity shows.
    let mut params = method.patch_view(&Params {
        bits: 1,
        check_bits: 0,
        ..method.params_for(1, p.len())
    });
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
    let preset = match method.preset() {
        Preset::Paper => "paper",
        Preset::Auto => "auto",
    };
    println!("capacity    {} bits (the {preset} preset)", an.capacity);
    let level = Params::auto_level_for(p.len());
    let m = 64 + method.check.unwrap_or(0);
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
    // The defaults: the library chooses the method, and detection needs only the key.
    progress.step("embedding");
    let t0 = std::time::Instant::now();
    let ctl = spectralmark::Control::default();
    let chosen =
        spectralmark::embed_recommended(&m, key.as_bytes(), &bits, &ctl).map_err(lib(path))?;
    let (out, params) = (&chosen.embedding, chosen.params);
    progress.done();
    println!(
        "embed     {payload} with the defaults in {:.2} s: method {}, {} payload + {} check bits in {} carriers",
        t0.elapsed().as_secs_f64(),
        params.method.method(),
        bits.len(),
        params.check_bits,
        params.bits
    );
    file.write(output, &out.positions).map_err(fail(OTHER))?;
    let back = load(output)?;
    let m2 = Mesh::new(&back.positions, &back.triangles).map_err(lib(output))?;
    progress.step("detecting");
    let t1 = std::time::Instant::now();
    let ko = spectralmark::detect_any(&m2, key.as_bytes(), &ctl).map_err(lib(output))?;
    progress.done();
    let d = &ko.detection;
    let found = d.verdict == spectralmark::Verdict::Found;
    println!(
        "detect    {output} with only the key in {:.2} s: {}, payload {}, method {} (p_false {:.1e} over {} readings)",
        t1.elapsed().as_secs_f64(),
        if found {
            "watermark found"
        } else {
            "NOT FOUND"
        },
        bits_to_hex(d.payload()),
        ko.params.method.method(),
        d.p_false,
        ko.readings
    );
    if !found || d.payload() != &bits[..] {
        return Err(Fail {
            code: BIT_ERRORS,
            msg: "the defaults' mark did not read back without any attack".into(),
        });
    }
    // Beside it, the paper's method as reproduced (raw mode: bits only, no verdict).
    let paper = Params::paper();
    progress.step("embedding (paper method)");
    let out_paper = spectralmark::embed(&m, key.as_bytes(), &bits, &paper).map_err(lib(path))?;
    progress.done();
    let wrong = spectralmark::detect_any(&m2, b"somebody else's key", &ctl).map_err(lib(output))?;
    println!(
        "wrong key {}",
        if wrong.detection.verdict == spectralmark::Verdict::Found {
            "FOUND (a false alarm)"
        } else {
            "no watermark of this key found"
        }
    );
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
        Attack::Crop(0.3),
    ];
    println!();
    println!(
        "{:<32} {:>26} {:>16}",
        "attack (then blind detection)",
        format!("defaults ({})", params.method.method()),
        "paper (spectral)"
    );
    for (i, attack) in attacks.iter().enumerate() {
        progress.step(&format!("attack: {attack}"));
        let seed = 1000 + i as u64;
        let (q, u) = attack.apply(&out.positions, &file.triangles, seed);
        let am2 = Mesh::new(&q, &u).map_err(lib(path))?;
        let ours = spectralmark::detect_any(&am2, key.as_bytes(), &ctl)
            .map_err(|e| e.to_string())
            .map(|ko| {
                let d = ko.detection;
                if d.verdict == spectralmark::Verdict::Found {
                    format!(
                        "found, {} / {} wrong",
                        bit_errors(&bits, d.payload()),
                        bits.len()
                    )
                } else {
                    // The bits as the embedding's own layout reads them, to show how far.
                    let own = spectralmark::detect(&am2, key.as_bytes(), &params)
                        .map(|d| bit_errors(&bits, d.payload()).to_string())
                        .unwrap_or_else(|_| "-".into());
                    format!("not found ({own} / {} wrong)", bits.len())
                }
            });
        let (q, u) = attack.apply(&out_paper.positions, &file.triangles, seed);
        let theirs = Mesh::new(&q, &u)
            .map_err(|e| e.to_string())
            .and_then(|am| {
                spectralmark::detect(&am, key.as_bytes(), &paper).map_err(|e| e.to_string())
            })
            .map(|d| format!("{} / {} wrong", bit_errors(&bits, &d.bits), bits.len()));
        progress.done();
        let cell = |r: Result<String, String>| r.unwrap_or_else(|e| format!("({e})"));
        println!(
            "{:<32} {:>26} {:>16}",
            attack.to_string(),
            cell(ours),
            cell(theirs)
        );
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
