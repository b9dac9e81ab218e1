//! Diagnosis of the surface method (issue 6) under noise and quantisation: how far the frame
//! moves, and the per-bit change of the soft value (ln ratio, in margin units) with its
//! regression on the marked value (-1: the attack erases the mark, 0: it only adds noise).
//! This is how the first version's loss on horse was traced to its unit of length (√area,
//! which noise inflates) and fixed (the radius of gyration).
//!
//! cargo run --release --example surface_diag -- MESH.obj
use spectralmark::eval::attacks::Attack;
use spectralmark::{Mesh, Method, Params};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (models, _) = tobj::load_obj(
        &a[1],
        &tobj::LoadOptions {
            triangulate: true,
            ..Default::default()
        },
    )
    .unwrap();
    let m = &models[0].mesh;
    let p: Vec<[f64; 3]> = m
        .positions
        .chunks(3)
        .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64])
        .collect();
    let t: Vec<[u32; 3]> = m.indices.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let params = Params {
        method: Method::Surface,
        ..Params::default()
    };
    {
        let mesh = Mesh::new(&p, &t).unwrap();
        let m = spectralmark::volume_moments(&mesh).unwrap();
        let tr = m.second[0][0] + m.second[1][1] + m.second[2][2];
        let rg = (tr / m.volume).sqrt();
        let area = spectralmark::eval::attacks::surface_area(&p, &t);
        println!("sqrt(area) / R_g = {:.3}", area.sqrt() / rg);
    }
    let mesh = Mesh::new(&p, &t).unwrap();
    let payload: Vec<bool> = (0..64).map(|i| i % 3 == 0).collect();
    let out = spectralmark::embed(&mesh, b"diag", &payload, &params).unwrap();
    let d0 =
        spectralmark::detect(&Mesh::new(&out.positions, &t).unwrap(), b"diag", &params).unwrap();
    for at in [
        Attack::Noise(0.003),
        Attack::Quantize(8),
        Attack::Noise(0.0),
    ] {
        let (q, u) = at.apply(&out.positions, &t, 7);
        let d = spectralmark::detect(&Mesh::new(&q, &u).unwrap(), b"diag", &params).unwrap();
        let f0 = spectralmark::frame(&Mesh::new(&out.positions, &t).unwrap()).unwrap();
        let f1 = spectralmark::frame(&Mesh::new(&q, &u).unwrap()).unwrap();
        let ang: Vec<f64> = (0..3)
            .map(|k| {
                let c: f64 = (0..3).map(|i| f0.axes[k][i] * f1.axes[k][i]).sum();
                c.abs().min(1.0).acos()
            })
            .collect();
        let dc: f64 = (0..3)
            .map(|i| (f0.centre[i] - f1.centre[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        println!(
            "  axes moved {:.2e} {:.2e} {:.2e} rad, centre {:.2e}",
            ang[0], ang[1], ang[2], dc
        );
        let diff: Vec<f64> = d
            .ratios
            .iter()
            .zip(&d0.ratios)
            .map(|(a, b)| a.ln() - b.ln())
            .collect();
        let mean = diff.iter().sum::<f64>() / 64.0;
        let sd = (diff.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 64.0).sqrt();
        let mut s: Vec<String> = diff
            .iter()
            .zip(&d0.ratios)
            .map(|(x, r)| format!("{:.1}:{x:.1}", r.ln()))
            .collect();
        let (sxy, sxx) = diff
            .iter()
            .zip(&d0.ratios)
            .fold((0.0, 0.0), |(a, b), (x, r)| {
                (a + x * r.ln(), b + r.ln() * r.ln())
            });
        println!("  regression of change on value: {:.2}", sxy / sxx);
        s.truncate(64);
        println!("{at}: mean {mean:.2} sd {sd:.2} | {}", s.join(" "));
    }
}
