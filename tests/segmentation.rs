//! Section 3, Algorithm 1 on a real mesh.
mod common;
use common::load;
use spectralmark::{Mesh, Params, SpectralParams, analyse};

#[test]
fn bunny_gets_n_equal_area_patches_and_the_same_labels_every_run() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params::default();
    let sp = params.as_spectral().unwrap();
    let a = analyse(&mesh, &p, b"segmentation", &params).unwrap();
    let seg = &a.segmentation;
    let full = seg.patches.iter().filter(|q| q.usable).count();
    // N full patches of A_p each fill A_t; the last patch of each layer holds the remainder.
    assert!(
        seg.patches.len() >= sp.patches && seg.patches.len() <= sp.patches + sp.layers,
        "{} patches",
        seg.patches.len()
    );
    assert!(full >= sp.patches - sp.layers, "{full} usable patches");
    let swept: f64 = seg.patches.iter().map(|q| q.swept_area).sum();
    let leak = (swept - seg.trimmed_area).abs() / seg.trimmed_area;
    println!(
        "patches {}, usable {full}, swept area leak {leak:.2e}",
        seg.patches.len()
    );
    assert!(leak < 1e-3, "the sweep accounts for A_t: leak {leak:e}");

    for (i, q) in seg.patches.iter().enumerate().filter(|(_, q)| q.usable) {
        let dev = (q.swept_area - seg.target_area).abs() / seg.target_area;
        assert!(
            dev < 0.05,
            "patch {i}: area {:.4e} vs A_p {:.4e} ({:.1} %)",
            q.swept_area,
            seg.target_area,
            dev * 100.0
        );
        assert!(q.vertices.len() >= sp.min_patch_vertices);
    }
    let b = analyse(&mesh, &p, b"segmentation", &params).unwrap();
    assert_eq!(a.segmentation.labels, b.segmentation.labels);
    assert_eq!(a.carriers, b.carriers);
}

#[test]
fn the_key_moves_the_trimming_and_the_carriers() {
    let (p, t) = load("bunny.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params::default();
    let a = analyse(&mesh, &p, b"key one", &params).unwrap();
    let b = analyse(&mesh, &p, b"key two", &params).unwrap();
    assert_ne!(
        a.segmentation.trimmed_area, b.segmentation.trimmed_area,
        "α comes from the key"
    );
    // A fixed α: the same patches, but the key still picks and orders the carriers.
    let fixed = Params {
        method: SpectralParams {
            alpha: Some(0.1),
            ..SpectralParams::default()
        }
        .into(),
        ..params
    };
    let a = analyse(&mesh, &p, b"key one", &fixed).unwrap();
    let b = analyse(&mesh, &p, b"key two", &fixed).unwrap();
    assert_eq!(a.segmentation.labels, b.segmentation.labels);
    assert_ne!(a.carriers, b.carriers);
}
