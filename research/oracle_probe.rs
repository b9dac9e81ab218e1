//! Issue 22 probe: oracle masking, the upper bound of what reshaping the moves by a per-vertex
//! gain can do for MSDM2. Round 0 embeds without masking; each further round uses as the
//! masking statistic (`SM_GAINFILE` of `masking2_experiments.patch`, which must be applied)
//! the product over the earlier rounds of median / local MSDM2 (`eval::msdm2::local_map` of
//! the last mark), so that the gain (statistic / median)^γ falls where the mark was seen.
//! Copy to examples/, then: cargo run --release --example oracle_probe -- GAMMA ROUNDS MESH
//! (key "masking probe 0", one payload).
use spectralmark::eval::{metrics, msdm2};
use spectralmark::{Mesh, Params, embed};

fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let gamma: f64 = args[1].parse().unwrap();
    let rounds: usize = args[2].parse().unwrap();
    let path = &args[3];
    let (p, t) = spectralmark::formats::read(path)
        .map(|m| (m.positions, m.triangles))
        .unwrap();
    let mesh = Mesh::new(&p, &t).unwrap();
    let seed = 0u64;
    let key = format!("masking probe {seed}");
    let mut params = Params::surface();
    let payload: Vec<bool> = (0..params.bits)
        .map(|i| splitmix(seed * 1000 + i as u64) & 1 == 1)
        .collect();
    let file = format!("/tmp/oracle_gain_{}.txt", std::process::id());
    // The statistic: 1 / local MSDM2 (visible: small), accumulated multiplicatively.
    let mut stat = vec![1.0f64; p.len()];
    for round in 0..=rounds {
        if round == 0 {
            params.as_surface_mut().unwrap().masking = 0.0;
            unsafe { std::env::remove_var("SM_GAINFILE") };
        } else {
            params.as_surface_mut().unwrap().masking = gamma;
            std::fs::write(
                &file,
                stat.iter().map(|x| format!("{x:e}\n")).collect::<String>(),
            )
            .unwrap();
            unsafe { std::env::set_var("SM_GAINFILE", &file) };
        }
        let out = embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
        let mrms = metrics::distortion(&p, &t, &out.positions, &t).mrms;
        let marked = Mesh::new(&out.positions, &t).unwrap();
        let v = msdm2::msdm2(&mesh, &marked).value;
        println!(
            "{path} oracle gamma {gamma} round {round}: MSDM2 {v:.4} MRMS {:.3}",
            mrms * 1e4
        );
        let lm = msdm2::local_map(&mesh, &marked);
        let mut finite: Vec<f64> = lm.iter().copied().filter(|x| x.is_finite()).collect();
        finite.sort_by(f64::total_cmp);
        let med = finite[finite.len() / 2];
        for i in 0..p.len() {
            let l = if lm[i].is_finite() { lm[i] } else { med };
            stat[i] *= (med / l.max(0.05 * med)).max(1e-3);
        }
    }
}
