//! Issue 21: the low-poly asset (`eval::lowpoly`), the surface method's wavelength ladder for
//! coarse meshes, and the Cho capacity message.
use spectralmark::eval::lowpoly;
use spectralmark::formats::{Kind, parse};
use spectralmark::methods::surface::{WAVELENGTH_LADDER, coarse_level_for};
use spectralmark::{ChoParams, Error, Mesh, MethodParams, Params, SurfaceParams, Verdict};
use spectralmark::{detect, embed};
use std::path::PathBuf;

fn meshes() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/meshes")
}

fn asset() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    lowpoly::from_dir(meshes()).unwrap()
}

fn load(name: &str) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let f = spectralmark::formats::read(&meshes().join(name).to_string_lossy()).unwrap();
    (f.positions, f.triangles)
}

fn payload(seed: usize) -> Vec<bool> {
    (0..48).map(|i| (i * 7 + seed * 3) % 5 < 2).collect()
}

#[test]
fn the_lowpoly_asset_has_three_parts_holes_and_duplicates_and_its_files_hold_it() {
    let (p, t) = asset();
    let mesh = Mesh::new(&p, &t).unwrap();
    let topo = mesh.topology();
    println!("{} vertices, {} triangles, {topo:?}", p.len(), t.len());
    assert_eq!(topo.parts, 3);
    assert!(topo.boundary_loops >= 6, "{topo:?}");
    assert!(topo.welded_duplicates >= 300, "{topo:?}");
    assert!((3000..=4500).contains(&p.len()), "{} vertices", p.len());
    assert_eq!((topo.isolated_vertices, topo.degenerate_faces), (0, 0));
    // Deterministic.
    assert_eq!(asset(), (p.clone(), t.clone()));
    // Both files read back as exactly this mesh (positions are f32 values).
    for (kind, bytes) in [
        (Kind::Ply, lowpoly::to_ply_f32(&p, &t)),
        (Kind::Obj, lowpoly::to_obj(&p, &t).into_bytes()),
    ] {
        let f = parse(kind, &bytes).unwrap();
        assert_eq!(f.positions, p, "{kind:?}");
        assert_eq!(f.triangles, t, "{kind:?}");
    }
}

#[test]
fn the_ladder_starts_at_the_defaults() {
    assert_eq!(SurfaceParams::at_level(0), Some(SurfaceParams::default()));
    assert_eq!(WAVELENGTH_LADDER[0], SurfaceParams::default().wavelength);
    assert!(SurfaceParams::at_level(WAVELENGTH_LADDER.len()).is_none());
    let (p, t) = load("bunny.obj");
    assert_eq!(coarse_level_for(&Mesh::new(&p, &t).unwrap(), 80), Some(0));
    // Too few vertices for 80 regions of 16.
    let (p, t) = load("spot.obj");
    assert_eq!(coarse_level_for(&Mesh::new(&p, &t).unwrap(), 200), None);
}

/// 48 payload + 32 check bits at the level `coarse_level_for` gives, read back exactly.
fn embeds_at_its_level(name: &str, p: &[[f64; 3]], t: &[[u32; 3]], want: usize) {
    let mesh = Mesh::new(p, t).unwrap();
    let level = coarse_level_for(&mesh, 80).unwrap();
    // Level 0 refuses these meshes as too coarse (the same test).
    assert_eq!(level, want, "{name}");
    let at = |k: usize| Params {
        bits: 80,
        check_bits: 32,
        method: MethodParams::Surface(SurfaceParams::at_level(k).unwrap()),
        ..Params::default()
    };
    if level > 0 {
        assert!(matches!(
            embed(&mesh, b"coarse", &payload(0), &at(level - 1)),
            Err(Error::InvalidParameter(_))
        ));
    }
    for seed in 0..2 {
        let key = format!("{name} coarse key {seed}");
        let out = embed(&mesh, key.as_bytes(), &payload(seed), &at(level))
            .unwrap_or_else(|e| panic!("{name} #{seed}: {e}"));
        let marked = Mesh::new(&out.positions, t).unwrap();
        let d = detect(&marked, key.as_bytes(), &at(level)).unwrap();
        assert_eq!(d.verdict, Verdict::Found, "{name} #{seed}");
        assert_eq!(d.payload(), &payload(seed)[..], "{name} #{seed}");
    }
}

#[test]
fn the_ladder_embeds_48_plus_32_bits_into_the_lowpoly_asset() {
    let (p, t) = asset();
    embeds_at_its_level("lowpoly", &p, &t, 1);
}

#[test]
fn the_ladder_embeds_48_plus_32_bits_into_spot() {
    let (p, t) = load("spot.obj");
    embeds_at_its_level("spot.obj", &p, &t, 1);
}

/// At level 1 the key "cow.obj coarse key 0" leaves 1 bit of 80 short (`Error::Unstable`) in
/// 16 rounds and in 32, where other keys settle; embedding with the defaults then takes the
/// next level (`embed_recommended` verifies each choice by reading it back), and key-only
/// detection finds it there.
#[test]
fn the_defaults_embed_48_bits_into_cow_for_every_key_and_read_them_with_the_key_alone() {
    let (p, t) = load("cow.obj");
    let mesh = Mesh::new(&p, &t).unwrap();
    for seed in 0..3 {
        let key = format!("cow.obj coarse key {seed}");
        let payload: Vec<bool> = payload(seed)[..48].to_vec();
        let ctl = spectralmark::Control::default();
        let r = spectralmark::embed_recommended(&mesh, key.as_bytes(), &payload, &ctl)
            .unwrap_or_else(|e| panic!("cow #{seed}: {e}"));
        assert!(
            r.params.as_surface().is_some(),
            "cow #{seed}: {:?}",
            r.params.method
        );
        let marked = Mesh::new(&r.embedding.positions, &t).unwrap();
        let k = spectralmark::detect_any(&marked, key.as_bytes(), &ctl).unwrap();
        assert_eq!(k.detection.verdict, Verdict::Found, "cow #{seed}");
        assert_eq!(k.detection.payload(), &payload[..], "cow #{seed}");
        assert_eq!(
            k.params, r.params,
            "cow #{seed}: read with the parameters it was embedded with"
        );
    }
}

#[test]
fn cho_carries_exactly_the_capacity_its_refusal_states() {
    // Spot and a copy of it at 0.1 of its size about the same centre (a second part inside
    // the first): no vertex has a norm between the copy's largest and spot's smallest, so the
    // histogram bins there are empty, and a key whose order puts one of them among its first
    // 48 carriers cannot carry 48 bits.
    let (p0, t0) = load("spot.obj");
    let c = [0, 1, 2].map(|d| p0.iter().map(|q| q[d]).sum::<f64>() / p0.len() as f64);
    let n = p0.len() as u32;
    let mut p = p0.clone();
    p.extend(
        p0.iter()
            .map(|q| [0, 1, 2].map(|d| c[d] + 0.1 * (q[d] - c[d]))),
    );
    let mut t = t0.clone();
    t.extend(t0.iter().map(|f| f.map(|i| i + n)));
    let mesh = Mesh::new(&p, &t).unwrap();
    let cho = |bits: usize| Params {
        bits,
        method: ChoParams::mean().into(),
        ..Params::default()
    };
    let bits_of = |n: usize| (0..n).map(|i| i % 3 == 0).collect::<Vec<bool>>();
    let mut tried = 0;
    for i in 0..100 {
        let key = format!("cho capacity {i}");
        let available = match embed(&mesh, key.as_bytes(), &bits_of(48), &cho(48)) {
            Err(Error::Capacity {
                requested: 48,
                available,
            }) if available >= 8 => available,
            _ => continue,
        };
        tried += 1;
        assert!(available < 48);
        let e = embed(&mesh, key.as_bytes(), &bits_of(48), &cho(48)).unwrap_err();
        assert!(
            e.to_string()
                .contains(&format!("can carry {available} bits")),
            "{e}"
        );
        let out = embed(&mesh, key.as_bytes(), &bits_of(available), &cho(available))
            .unwrap_or_else(|e| panic!("key {i}: {available} bits: {e}"));
        let marked = Mesh::new(&out.positions, &t).unwrap();
        let d = detect(&marked, key.as_bytes(), &cho(available)).unwrap();
        assert_eq!(d.bits, bits_of(available), "key {i}");
        assert_eq!(
            embed(
                &mesh,
                key.as_bytes(),
                &bits_of(available + 1),
                &cho(available + 1)
            )
            .unwrap_err(),
            Error::Capacity {
                requested: available + 1,
                available
            },
            "key {i}"
        );
        if tried == 3 {
            break;
        }
    }
    assert!(tried > 0, "no key met an empty bin among its first 48");
}
