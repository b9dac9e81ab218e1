//! Issue 27: mirror-symmetric objects. The sign rule of section 2 (M300 > 0, M030 > 0) cannot
//! decide an axis across which the object is symmetric; a mild edit then flips the frame, and
//! with it every region. Detection with check bits reads under each orientation the rule does
//! not decide (`Frame::candidates`) and keeps the one whose check passes.

mod common;

use spectralmark::eval::{attacks, symmetric};
use spectralmark::{Mesh, Method, Params, Verdict, frame, verdict};

type Solid = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// The bunny mirrored across the plane through its centre normal to its second axis.
fn mirrored_bunny() -> Solid {
    let (p, t) = common::load("bunny.obj");
    let f = frame(&Mesh::new(&p, &t).unwrap()).unwrap();
    symmetric::mirror_half(&p, &t, f.centre, f.axes[1])
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[test]
fn a_mirrored_mesh_is_symmetric_and_its_frame_offers_both_orientations() {
    let (p, t) = mirrored_bunny();
    let mesh = Mesh::new(&p, &t).unwrap();
    let f = frame(&mesh).unwrap();
    // The mirror plane's normal is a principal axis (w2 here, as for the bunny) and its
    // third moment vanishes to rounding.
    assert!(f.skew[1] < 1e-9, "skew {:?}", f.skew);
    assert!(
        f.skew[0] > spectralmark::align::DECISIVE_SKEW,
        "{:?}",
        f.skew
    );
    let c = f.candidates();
    assert_eq!(c.len(), 2);
    // The second candidate is the half-turn about w1: w1 kept, w2 and w3 negated.
    for d in 0..3 {
        assert_eq!(c[1].axes[0][d], f.axes[0][d]);
        assert_eq!(c[1].axes[1][d], -f.axes[1][d]);
        assert_eq!(c[1].axes[2][d], -f.axes[2][d]);
    }
    // Still right-handed.
    let w = c[1].axes;
    let cross = [
        w[0][1] * w[1][2] - w[0][2] * w[1][1],
        w[0][2] * w[1][0] - w[0][0] * w[1][2],
        w[0][0] * w[1][1] - w[0][1] * w[1][0],
    ];
    assert!((dot(cross, w[2]) - 1.0).abs() < 1e-12);
    // An asymmetric shared mesh offers only its own frame.
    let (q, s) = common::load("rocker-arm.obj");
    assert_eq!(
        frame(&Mesh::new(&q, &s).unwrap())
            .unwrap()
            .candidates()
            .len(),
        1
    );
}

/// Stretches the half of the object on the -w2 side of frame `f`'s centre along w2 by the
/// factor 1 + `amount`, so that the sign rule then points w2 against `f`'s: the mildest edit that tips M030 (a rigid move of one half would keep the
/// shape mirror-symmetric about a shifted plane).
fn tip_w2(p: &[[f64; 3]], f: &spectralmark::Frame, amount: f64) -> Vec<[f64; 3]> {
    p.iter()
        .map(|&q| {
            let y = dot(
                [q[0] - f.centre[0], q[1] - f.centre[1], q[2] - f.centre[2]],
                f.axes[1],
            );
            // The rule made M030 >= 0 (the +y side reaches further): stretch the -y side.
            let k = if y < 0.0 { amount * y } else { 0.0 };
            [0, 1, 2].map(|d| q[d] + k * f.axes[1][d])
        })
        .collect()
}

/// The surface method, M = 64 of which 16 check bits: detection can tell orientations apart.
fn surface_with_check() -> Params {
    Params {
        bits: 64,
        check_bits: 16,
        ..Params::for_method(Method::Surface)
    }
}

#[test]
fn the_surface_method_reads_a_symmetric_object_whose_frame_flipped() {
    let (p, t) = mirrored_bunny();
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = surface_with_check();
    let payload: Vec<bool> = (0..48).map(|i| (i * 5 + 1) % 7 < 3).collect();
    let mut carried = payload.clone();
    carried.extend(verdict::check_value(&payload, 16));
    let marked = spectralmark::embed(&mesh, b"symmetric", &payload, &params).unwrap();
    // The embedding verified its regions in the frame the rule gives its output.
    let before = frame(&Mesh::new(&marked.positions, &t).unwrap()).unwrap();
    let edited = tip_w2(&marked.positions, &before, 1e-3);
    let suspect = Mesh::new(&edited, &t).unwrap();
    let after = frame(&suspect).unwrap();
    // The edit is mild (half the object 0.1 % longer along w2), yet the rule now points w2
    // the other way.
    assert!(
        dot(before.axes[1], after.axes[1]) < -0.999,
        "skew {:?} -> {:?}",
        before.skew,
        after.skew
    );
    assert!(dot(before.axes[0], after.axes[0]) > 0.999);
    let d = spectralmark::detect(&suspect, b"symmetric", &params).unwrap();
    assert_eq!(d.verdict, Verdict::Found);
    assert_eq!(d.bits, carried);
    assert_eq!(d.orientations, 2);
    // The second orientation is one more chance for a wrong key: counted.
    assert_eq!(
        d.p_false,
        2.0 * spectralmark::verdict::p_unseal(params.bits, params.check_bits)
    );
}

#[test]
fn mild_attacks_on_a_symmetric_object_keep_the_payload() {
    let (p, t) = mirrored_bunny();
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = surface_with_check();
    for k in 0..3u64 {
        let key = format!("sym-{k}");
        let payload: Vec<bool> = (0..48)
            .map(|i| ((i as u64 * 13 + k * 7) % 11) < 5)
            .collect();
        let mut carried = payload.clone();
        carried.extend(verdict::check_value(&payload, 16));
        let m = spectralmark::embed(&mesh, key.as_bytes(), &payload, &params).unwrap();
        for (name, q) in [
            ("noise 0.1 %", attacks::noise(&m.positions, 0.001, k + 1)),
            ("quantisation 9 bits", attacks::quantize(&m.positions, 9)),
            (
                "smoothing 5 it",
                attacks::smooth(&m.positions, &t, attacks::SMOOTH_LAMBDA, 5),
            ),
        ] {
            let d =
                spectralmark::detect(&Mesh::new(&q, &t).unwrap(), key.as_bytes(), &params).unwrap();
            let wrong = d.bits.iter().zip(&carried).filter(|(a, b)| a != b).count();
            assert!(wrong <= 2, "key {k}, {name}: {wrong} of 64 wrong");
            if wrong == 0 {
                assert_eq!(d.verdict, Verdict::Found, "key {k}, {name}");
            }
        }
    }
}
