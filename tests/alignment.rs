//! Section 2: volume moments against analytic truths, and the uniqueness of the frame.
mod common;
use common::{Rng, apply, ellipsoid, load, similarity_and_shuffle};
use spectralmark::{Mesh, frame, volume_moments};

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale
}

/// Axis-aligned box [0,a]x[0,b]x[0,c] shifted by `o`, faces wound outwards.
fn box_mesh(a: f64, b: f64, c: f64, o: [f64; 3]) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let mut p = Vec::new();
    for i in 0..8 {
        p.push([
            o[0] + a * (i & 1) as f64,
            o[1] + b * ((i >> 1) & 1) as f64,
            o[2] + c * ((i >> 2) & 1) as f64,
        ]);
    }
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let t = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    (p, t)
}

#[test]
fn box_moments_are_analytic() {
    let (a, b, c) = (2.0, 3.0, 5.0);
    let o = [10.0, -4.0, 7.0];
    let (p, t) = box_mesh(a, b, c, o);
    let m = volume_moments(&Mesh::new(&p, &t).unwrap()).unwrap();
    let v = a * b * c;
    assert!(rel(m.volume, v, v) < 1e-12, "volume {}", m.volume);
    for k in 0..3 {
        let want = o[k] + [a, b, c][k] / 2.0;
        assert!(
            (m.centre[k] - want).abs() < 1e-12 * 10.0,
            "centre {:?}",
            m.centre
        );
    }
    // Central second moments of a box: V·side²/12 on the diagonal, 0 elsewhere.
    let diag = [v * a * a / 12.0, v * b * b / 12.0, v * c * c / 12.0];
    for i in 0..3 {
        for j in 0..3 {
            let want = if i == j { diag[i] } else { 0.0 };
            assert!(
                rel(m.second[i][j], want, diag[2]) < 1e-10,
                "second[{i}][{j}] = {}",
                m.second[i][j]
            );
        }
    }
}

#[test]
fn rotated_box_moments_rotate() {
    let (a, b, c) = (1.0, 2.0, 4.0);
    let (p, t) = box_mesh(a, b, c, [-0.5, -1.0, -2.0]);
    let mut rng = Rng(11);
    let r = rng.rotation();
    let tr = [3.0, -2.0, 1.5];
    let q: Vec<[f64; 3]> = p.iter().map(|&x| apply(&r, 1.0, tr, x)).collect();
    let m = volume_moments(&Mesh::new(&q, &t).unwrap()).unwrap();
    let v = a * b * c;
    assert!(rel(m.volume, v, v) < 1e-12);
    for k in 0..3 {
        assert!((m.centre[k] - tr[k]).abs() < 1e-12, "centre {:?}", m.centre);
    }
    // R diag R^T
    let d = [v * a * a / 12.0, v * b * b / 12.0, v * c * c / 12.0];
    for i in 0..3 {
        for j in 0..3 {
            let want: f64 = (0..3).map(|k| r[i][k] * d[k] * r[j][k]).sum();
            assert!(rel(m.second[i][j], want, d[2]) < 1e-10);
        }
    }
    // The frame's first axis is the box's long side (c along z before rotation).
    let f = frame(&Mesh::new(&q, &t).unwrap()).unwrap();
    let long = [r[0][2], r[1][2], r[2][2]];
    let cos: f64 = (0..3).map(|k| f.axes[0][k] * long[k]).sum();
    assert!((cos.abs() - 1.0).abs() < 1e-9, "w1 . long axis = {cos}");
}

#[test]
fn ellipsoid_moments_are_analytic() {
    use std::f64::consts::PI;
    let (a, b, c) = (3.0, 2.0, 1.0);
    let (p, t) = ellipsoid(a, b, c, 400, 800);
    let m = volume_moments(&Mesh::new(&p, &t).unwrap()).unwrap();
    let v = 4.0 / 3.0 * PI * a * b * c;
    assert!(rel(m.volume, v, v) < 1e-3, "volume {} vs {}", m.volume, v);
    for k in 0..3 {
        assert!(m.centre[k].abs() < 1e-3 * a, "centre {:?}", m.centre);
    }
    // ∫x² over an ellipsoid: V a²/5.
    let d = [v * a * a / 5.0, v * b * b / 5.0, v * c * c / 5.0];
    for i in 0..3 {
        for j in 0..3 {
            let want = if i == j { d[i] } else { 0.0 };
            let scale = if i == j { d[i] } else { d[0] };
            assert!(
                rel(m.second[i][j], want, scale) < 1e-3,
                "second[{i}][{j}] {} vs {want}",
                m.second[i][j]
            );
        }
    }
}

fn assert_same_frame(
    f: &spectralmark::Frame,
    g: &spectralmark::Frame,
    r: &[[f64; 3]; 3],
    tol: f64,
) {
    for i in 0..3 {
        let rotated: Vec<f64> = (0..3)
            .map(|k| (0..3).map(|j| r[k][j] * f.axes[i][j]).sum())
            .collect();
        let cos: f64 = (0..3).map(|k| rotated[k] * g.axes[i][k]).sum();
        assert!(cos > 1.0 - tol, "axis {i}: cos {cos}");
    }
}

#[test]
fn frame_is_invariant_under_similarity_and_reordering() {
    let (p, t) = load("bunny.obj");
    let f = frame(&Mesh::new(&p, &t).unwrap()).unwrap();
    let mut rng = Rng(3);
    for _ in 0..3 {
        let mut probe = Rng(rng.next_u64());
        let mut copy = Rng(probe.0);
        let (q, u) = similarity_and_shuffle(&mut probe, &p, &t);
        let r = copy.rotation();
        let g = frame(&Mesh::new(&q, &u).unwrap()).unwrap();
        assert_same_frame(&f, &g, &r, 1e-9);
        assert!(g.m300 > 0.0 && g.m030 > 0.0);
        let w3 = [
            g.axes[0][1] * g.axes[1][2] - g.axes[0][2] * g.axes[1][1],
            g.axes[0][2] * g.axes[1][0] - g.axes[0][0] * g.axes[1][2],
            g.axes[0][0] * g.axes[1][1] - g.axes[0][1] * g.axes[1][0],
        ];
        assert!(
            (0..3).all(|k| (w3[k] - g.axes[2][k]).abs() < 1e-12),
            "right-handed"
        );
    }
}

#[test]
fn inside_out_mesh_gets_the_frame_of_the_outward_one() {
    let (p, t) = load("horse.obj");
    let inward = Mesh::new(&p, &t).unwrap();
    assert!(
        volume_moments(&inward).unwrap().signed_volume < 0.0,
        "horse.obj winds inward"
    );
    let flipped: Vec<[u32; 3]> = t.iter().map(|f| [f[0], f[2], f[1]]).collect();
    let outward = Mesh::new(&p, &flipped).unwrap();
    let (mi, mo) = (
        volume_moments(&inward).unwrap(),
        volume_moments(&outward).unwrap(),
    );
    assert!(mo.signed_volume > 0.0);
    assert!(rel(mi.volume, mo.volume, mo.volume) < 1e-12);
    let (fi, fo) = (frame(&inward).unwrap(), frame(&outward).unwrap());
    let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert_same_frame(&fi, &fo, &id, 1e-12);
}

#[test]
fn mirrored_mesh_still_gets_a_right_handed_frame_with_positive_third_moments() {
    let (p, t) = load("rocker-arm.obj");
    // A reflection also flips the winding: the orientation correction must not hide the
    // third-order test (the pitfall of fixing signs before handedness).
    let q: Vec<[f64; 3]> = p.iter().map(|v| [-v[0], v[1], v[2]]).collect();
    let f = frame(&Mesh::new(&q, &t).unwrap()).unwrap();
    assert!(f.m300 > 0.0 && f.m030 > 0.0);
    let g = frame(&Mesh::new(&p, &t).unwrap()).unwrap();
    // Mirror image: w1 and w2 are the mirrored axes of the original (same signs of M300, M030).
    for i in 0..2 {
        let m = [-g.axes[i][0], g.axes[i][1], g.axes[i][2]];
        let cos: f64 = (0..3).map(|k| m[k] * f.axes[i][k]).sum();
        assert!(cos > 1.0 - 1e-9, "axis {i}: {cos}");
    }
}

#[test]
fn flat_sheet_falls_back_to_surface_moments() {
    // A unit square in z = 0: no volume, so area moments define the frame.
    let p = vec![
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [2.0, 1.0, 0.0],
    ];
    let t = vec![[0, 1, 2], [1, 3, 2]];
    let mesh = Mesh::new(&p, &t).unwrap();
    let m = volume_moments(&mesh).unwrap();
    assert_eq!(m.basis, spectralmark::MomentBasis::Surface);
    assert!((m.volume - 2.0).abs() < 1e-12, "area {}", m.volume);
    assert!((m.centre[0] - 1.0).abs() < 1e-12 && (m.centre[1] - 0.5).abs() < 1e-12);
    // ∫ (x - 1)² dA over [0,2]x[0,1] = 2/3; ∫ (y - 1/2)² dA = 1/6.
    assert!((m.second[0][0] - 2.0 / 3.0).abs() < 1e-12, "{:?}", m.second);
    assert!((m.second[1][1] - 1.0 / 6.0).abs() < 1e-12);
    let f = frame(&mesh).unwrap();
    assert!((f.axes[0][0].abs() - 1.0).abs() < 1e-12 && (f.axes[2][2].abs() - 1.0).abs() < 1e-12);
}
