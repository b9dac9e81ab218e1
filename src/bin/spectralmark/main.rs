//! `spectralmark`: embed and blindly detect a watermark in OBJ meshes.

mod obj;

use clap::{Parser, Subcommand};
use spectralmark::{Mesh, Params};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "spectralmark",
    version,
    about = "Blind spectral watermarking of triangle meshes (Luo et al. 2009)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Worker threads (0: all cores). Results are identical for any value.
    #[arg(long, global = true, default_value_t = 0)]
    threads: usize,
}

#[derive(clap::Args, Clone)]
struct MethodArgs {
    /// Patches N (eq. 9).
    #[arg(long, default_value_t = Params::default().patches)]
    patches: usize,
    /// Layers κ (eq. 7).
    #[arg(long, default_value_t = Params::default().layers)]
    layers: usize,
    /// Embedding strength K (eq. 18).
    #[arg(long, default_value_t = Params::default().strength)]
    strength: f64,
    /// Detection threshold T (eq. 21).
    #[arg(long, default_value_t = Params::default().threshold)]
    threshold: f64,
    /// Trimming α (eq. 5); by default the key chooses it.
    #[arg(long)]
    alpha: Option<f64>,
}

impl MethodArgs {
    fn params(&self, bits: usize) -> Params {
        Params {
            patches: self.patches,
            layers: self.layers,
            strength: self.strength,
            threshold: self.threshold,
            alpha: self.alpha,
            bits,
            ..Params::default()
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Embed a 64-bit payload into the bundled Stanford bunny, write it, read it back blindly.
    Demo {
        /// Mesh to use instead of the bundled bunny.
        #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/data/bunny.obj"))]
        mesh: String,
        /// Where to write the watermarked mesh.
        #[arg(long, default_value = "bunny-marked.obj")]
        output: String,
    },
    /// Watermark IN and write OUT (only vertex positions change).
    Embed {
        input: String,
        output: String,
        #[arg(long)]
        key: String,
        /// Payload as hex; its length in bits is 4 x the number of digits.
        #[arg(long, default_value = "5a17c0de2026beef")]
        payload: String,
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
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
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

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Demo { mesh, output } => {
            let (key, payload) = ("spectralmark demo key", "5a17c0de2026beef");
            let bits = hex_to_bits(payload)?;
            let file = obj::read(&mesh)?;
            let m =
                Mesh::new(&file.positions, &file.triangles).map_err(|e| format!("{mesh}: {e}"))?;
            println!(
                "mesh      {mesh}: {} vertices, {} triangles",
                m.vertex_count(),
                m.triangle_count()
            );
            let params = Params::default();
            let t0 = std::time::Instant::now();
            let out = spectralmark::embed(&m, key.as_bytes(), &bits, &params)
                .map_err(|e| e.to_string())?;
            let r = &out.report;
            println!(
                "embed     {payload} into {} of {} usable patches in {:.2} s ({} round(s), smallest margin {:.3})",
                r.patches_used,
                r.capacity,
                t0.elapsed().as_secs_f64(),
                r.iterations,
                r.min_margin
            );
            std::fs::write(&output, obj::rewrite(&file, &out.positions))
                .map_err(|e| format!("cannot write {output}: {e}"))?;
            let back = obj::read(&output)?;
            let m2 = Mesh::new(&back.positions, &back.triangles).map_err(|e| e.to_string())?;
            let t1 = std::time::Instant::now();
            let d =
                spectralmark::detect(&m2, key.as_bytes(), &params).map_err(|e| e.to_string())?;
            let errors = bits.iter().zip(&d.bits).filter(|(a, b)| a != b).count();
            println!(
                "detect    {} from {output} (blind) in {:.2} s: {errors} bit errors of {}, smallest margin {:.3}",
                bits_to_hex(&d.bits),
                t1.elapsed().as_secs_f64(),
                bits.len(),
                d.min_margin
            );
            if errors > 0 {
                return Err(format!("{errors} bit errors"));
            }
            Ok(())
        }
        Command::Embed {
            input,
            output,
            key,
            payload,
            method,
        } => {
            let bits = hex_to_bits(&payload)?;
            let file = obj::read(&input)?;
            let mesh =
                Mesh::new(&file.positions, &file.triangles).map_err(|e| format!("{input}: {e}"))?;
            let params = method.params(bits.len());
            let out = spectralmark::embed(&mesh, key.as_bytes(), &bits, &params)
                .map_err(|e| format!("{input}: {e}"))?;
            std::fs::write(&output, obj::rewrite(&file, &out.positions))
                .map_err(|e| format!("cannot write {output}: {e}"))?;
            let r = &out.report;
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
            Ok(())
        }
        Command::Detect {
            input,
            key,
            bits,
            expect,
            json,
            method,
        } => {
            let file = obj::read(&input)?;
            let mesh =
                Mesh::new(&file.positions, &file.triangles).map_err(|e| format!("{input}: {e}"))?;
            let expect = expect.map(|h| hex_to_bits(&h)).transpose()?;
            let bits = expect.as_ref().map_or(bits, Vec::len);
            let d = spectralmark::detect(&mesh, key.as_bytes(), &method.params(bits))
                .map_err(|e| format!("{input}: {e}"))?;
            let errors = expect
                .as_ref()
                .map(|e| e.iter().zip(&d.bits).filter(|(a, b)| a != b).count());
            let hex = bits_to_hex(&d.bits);
            if json {
                let ratios: Vec<String> = d.ratios.iter().map(|r| format!("{r:?}")).collect();
                let mut s = format!(
                    "{{\"payload\":\"{hex}\",\"bits\":{},\"ratios\":[{}],\"min_margin\":{:?}",
                    d.bits.len(),
                    ratios.join(","),
                    d.min_margin
                );
                if let Some(e) = errors {
                    s += &format!(",\"bit_errors\":{e}");
                }
                println!("{s}}}");
            } else {
                println!("payload {hex}");
                println!("smallest margin {:.3} (1 = on the threshold)", d.min_margin);
                if let Some(e) = errors {
                    println!("bit errors {e} / {}", d.bits.len());
                }
            }
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if cli.threads > 0 {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(cli.threads)
            .build_global()
        {
            eprintln!("spectralmark: cannot set threads: {e}");
            return ExitCode::from(2);
        }
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("spectralmark: {e}");
            ExitCode::FAILURE
        }
    }
}
