//! Issue 22 probe (masking, part 2): MSDM2, MRMS and BER of the surface method over a few
//! keys, with the default or overridden parameters and the experimental move shapes of
//! `masking2_experiments.patch`. Not built here: copy it to examples/ and run
//!
//!   cargo run --release --example feather_probe -- KEYS GAMMA MESH...
//!
//! KEYS keys ("masking probe 0", ...; 64 random bits each), GAMMA the masking exponent
//! (`SurfaceParams::masking`, 0 = off). WAVELENGTH, FILTER, MARGIN override the defaults. With
//! the patch applied to src/methods/surface.rs (`git apply research/masking2_experiments.patch`;
//! measured on commit eb789a5), also:
//! - SM_FEATHER=f: each round's per-vertex move heat-filtered, √t = f wavelengths, and scaled
//!   by 1 + t ω² (what the filter takes from a wave at ω): the move feathered across region
//!   borders (hypothesis 1);
//! - SM_MASKSTAT=msdm / msdm_mu: the masking statistic σ + 1 (or σ + μ + 1) of MSDM2's own
//!   curvature field (`eval::msdm2::curvature` at radius 0.003 L, × L) over a heat window of
//!   √t = SM_MASKWIN × L (default 0.0075, MSDM2's middle window h/2), instead of the roughness
//!   (hypothesis 3): K = 1 and σ, μ are what MSDM2's contrast and luminance terms divide by;
//! - SM_NORMAL=1: moves along the original's vertex normals instead of the filtered ones;
//! - SM_QMARGIN=α: region j's margin × (q_j / median q)^(α/2), clamped to [0.6, 2.5] and
//!   normalised to mean 1, q_j the region's decoy power on the original (its own correlation
//!   with patterns of the wavelength);
//! - SM_GAINFILE=path: the masking statistic read from a file (`oracle_probe.rs`);
//! - SM_SUBDIV_DETECT=c: a suspect whose mean edge exceeds c times the original's is
//!   midpoint-subdivided until it does not, before detection (session 15);
//! - CHECK=c: 64 payload bits plus c check bits carried (session 17).
//!
//! Prints per mesh: MSDM2 (mean and per key), MRMS (1e-4), the local MSDM2 (cube mean) at the
//! 10 % of vertices where the displacement jumps most between neighbours against the rest,
//! and BER after no attack, noise 0.5 %, smoothing 10 / 30 it (λ 0.1), quantisation 8 / 7
//! bits, simplification to 30 % / 10 % of the faces.
use spectralmark::eval::attacks::Attack;
use spectralmark::eval::{metrics, msdm2};
use spectralmark::{Mesh, Params, detect, embed};

fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let keys: u64 = args[1].parse().unwrap();
    let gamma: f64 = args[2].parse().unwrap();
    let attacks = [
        Attack::Noise(0.005),
        Attack::Smooth {
            lambda: 0.1,
            iterations: 10,
        },
        Attack::Smooth {
            lambda: 0.1,
            iterations: 30,
        },
        Attack::Quantize(8),
        Attack::Quantize(7),
        Attack::Simplify(0.3),
        Attack::Simplify(0.1),
    ];
    for path in &args[3..] {
        let (p, t) = spectralmark::formats::read(path)
            .map(|m| (m.positions, m.triangles))
            .unwrap();
        let mesh = Mesh::new(&p, &t).unwrap();
        let mut params = Params::surface();
        {
            // Optional overrides of the defaults: WAVELENGTH, FILTER, MARGIN.
            let sp = params.as_surface_mut().unwrap();
            sp.masking = gamma;
            let var = |n: &str| std::env::var(n).ok().and_then(|x| x.parse::<f64>().ok());
            if let Some(w) = var("WAVELENGTH") {
                sp.wavelength = w;
            }
            if let Some(w) = var("FILTER") {
                sp.filter = w;
            }
            if let Some(w) = var("MARGIN") {
                sp.margin = w;
            }
        }
        // CHECK=c: 64 payload bits plus c check bits carried (the crop probe's setting).
        if let Some(c) = std::env::var("CHECK")
            .ok()
            .and_then(|x| x.parse::<usize>().ok())
        {
            params.check_bits = c;
            params.bits = 64 + c;
        }
        let payload_bits = params.bits - params.check_bits;
        let (mut msd, mut mrms, mut jump_hi, mut jump_lo) = (0.0, 0.0, 0.0, 0.0);
        let mut errs = vec![0usize; attacks.len() + 1];
        let mut per_key = Vec::new();
        for seed in 0..keys {
            let key = format!("masking probe {seed}");
            let payload: Vec<bool> = (0..payload_bits)
                .map(|i| splitmix(seed * 1000 + i as u64) & 1 == 1)
                .collect();
            let out = embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
            mrms += metrics::distortion(&p, &t, &out.positions, &t).mrms;
            let marked = Mesh::new(&out.positions, &t).unwrap();
            let v = msdm2::msdm2(&mesh, &marked).value;
            msd += v;
            per_key.push(v);
            // Jump of the displacement between neighbours, per vertex (max over its edges).
            let disp: Vec<[f64; 3]> = p
                .iter()
                .zip(&out.positions)
                .map(|(a, b)| [b[0] - a[0], b[1] - a[1], b[2] - a[2]])
                .collect();
            let mut jump = vec![0.0f64; p.len()];
            for f in &t {
                for k in 0..3 {
                    let (a, b) = (f[k] as usize, f[(k + 1) % 3] as usize);
                    let d: f64 = (0..3)
                        .map(|c| (disp[a][c] - disp[b][c]).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    jump[a] = jump[a].max(d);
                    jump[b] = jump[b].max(d);
                }
            }
            let lm = msdm2::local_map(&mesh, &marked);
            let mut order: Vec<usize> = (0..p.len()).filter(|&v| lm[v].is_finite()).collect();
            order.sort_by(|&a, &b| jump[b].total_cmp(&jump[a]));
            let cut = order.len() / 10;
            let cube = |vs: &[usize]| {
                (vs.iter().map(|&v| lm[v].powi(3)).sum::<f64>() / vs.len() as f64).cbrt()
            };
            jump_hi += cube(&order[..cut]);
            jump_lo += cube(&order[cut..]);
            let count = |b: &[bool]| b.iter().zip(&payload).filter(|(x, y)| x != y).count();
            errs[0] += count(&detect(&marked, key.as_bytes(), &params).unwrap().bits);
            for (i, a) in attacks.iter().enumerate() {
                let (mut q, mut u) = a.apply(&out.positions, &t, splitmix(seed ^ (i as u64) << 32));
                // Detector-side midpoint subdivision of a suspect much coarser than the original.
                if let Some(c) = std::env::var("SM_SUBDIV_DETECT")
                    .ok()
                    .and_then(|x| x.parse::<f64>().ok())
                {
                    let edge = |q: &[[f64; 3]], u: &[[u32; 3]]| {
                        let mut s = 0.0;
                        for f in u {
                            for k in 0..3 {
                                let (a, b) = (q[f[k] as usize], q[f[(k + 1) % 3] as usize]);
                                s += ((a[0] - b[0]).powi(2)
                                    + (a[1] - b[1]).powi(2)
                                    + (a[2] - b[2]).powi(2))
                                .sqrt();
                            }
                        }
                        s / (3 * u.len()) as f64
                    };
                    let e0 = edge(&p, &t);
                    while edge(&q, &u) > c * e0 {
                        let (q2, u2) = spectralmark::eval::attacks::subdivide(&q, &u);
                        q = q2;
                        u = u2;
                    }
                }
                let e = Mesh::new(&q, &u)
                    .ok()
                    .and_then(|m| detect(&m, key.as_bytes(), &params).ok())
                    .map_or(payload_bits / 2, |d| count(&d.bits));
                errs[i + 1] += e;
            }
        }
        let n = keys as f64;
        let total = (keys as usize * payload_bits) as f64;
        let ber: Vec<String> = errs
            .iter()
            .map(|&e| format!("{:.3}", e as f64 / total))
            .collect();
        let pk: Vec<String> = per_key.iter().map(|v| format!("{v:.3}")).collect();
        println!(
            "{path} {:?} feather {} gamma {gamma}: MSDM2 {:.4} [{}] MRMS {:.3} | lmsdm jumpy10% {:.4} rest {:.4} | BER none/n0.5/s10/s30/q8/q7/simp30/simp10 {}",
            params
                .as_surface()
                .map(|s| (s.wavelength, s.filter, s.margin)),
            std::env::var("SM_FEATHER").unwrap_or_default(),
            msd / n,
            pk.join(" "),
            mrms / n * 1e4,
            jump_hi / n,
            jump_lo / n,
            ber.join(" ")
        );
    }
}
