//! Hostile input: the documented size limits and memory budget, and a regression test for
//! every crash the fuzz targets (fuzz/) found.
mod common;
// The fuzz targets' bodies: every input in tests/fuzz-regressions/TARGET/ is replayed
// through the target's own assertions.
#[cfg(feature = "formats")]
#[path = "../fuzz/fuzz_targets/common.rs"]
mod harness;
use common::{ellipsoid, roughen};
use spectralmark::ffi::{SmParams, SmStatus, sm_detect, sm_embed, sm_params_default};
use spectralmark::{
    DEFAULT_MEMORY_BUDGET, Error, MAX_TRIANGLES, MAX_VERTICES, Mesh, Params, SpectralParams,
};

fn default_sm_params() -> SmParams {
    let mut p = std::mem::MaybeUninit::uninit();
    assert_eq!(
        unsafe { sm_params_default(p.as_mut_ptr()) },
        SmStatus::SM_OK
    );
    unsafe { p.assume_init() }
}

fn tetra() -> (Vec<f64>, Vec<u32>) {
    (
        vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        vec![0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3],
    )
}

/// sm_detect on the given counts over a tetrahedron's buffers; returns the status and
/// whether the outputs stayed untouched.
fn detect_with(vertex_count: usize, triangle_count: usize, params: &SmParams) -> (SmStatus, bool) {
    let (pos, idx) = tetra();
    let mut bits = [9u8; 64];
    let mut ratios = [-1.0f64; 64];
    let mut margin = -1.0f64;
    let s = unsafe {
        sm_detect(
            pos.as_ptr(),
            vertex_count,
            24,
            idx.as_ptr(),
            triangle_count,
            b"k".as_ptr(),
            1,
            params,
            64,
            bits.as_mut_ptr(),
            ratios.as_mut_ptr(),
            &mut margin,
        )
    };
    let untouched =
        bits.iter().all(|&b| b == 9) && ratios.iter().all(|&r| r == -1.0) && margin == -1.0;
    (s, untouched)
}

#[test]
fn the_documented_limits_and_default_budget() {
    assert_eq!(MAX_VERTICES, 67_108_864);
    assert_eq!(MAX_TRIANGLES, 134_217_728);
    assert_eq!(DEFAULT_MEMORY_BUDGET, 8 << 30);
    assert_eq!(Params::default().memory_budget, 8 << 30);
    assert_eq!(default_sm_params().memory_budget, 8 << 30);
    assert_eq!(spectralmark::ffi::SM_MAX_VERTICES, MAX_VERTICES);
    assert_eq!(spectralmark::ffi::SM_MAX_TRIANGLES, MAX_TRIANGLES);
}

#[test]
fn counts_beyond_the_maximum_are_refused_before_any_read() {
    // The buffers hold 4 vertices and 4 triangles: a read of the claimed counts would run far
    // past them (ASan would report it), so the refusal must come first.
    let p = default_sm_params();
    let (s, untouched) = detect_with(MAX_VERTICES + 1, 4, &p);
    assert_eq!((s, untouched), (SmStatus::SM_ERR_MESH_TOO_LARGE, true));
    let (s, untouched) = detect_with(4, MAX_TRIANGLES + 1, &p);
    assert_eq!((s, untouched), (SmStatus::SM_ERR_MESH_TOO_LARGE, true));
    // At the limit the size check passes; the budget is the next guard (64 Mi vertices
    // would need 20 GiB > 8 GiB), again before reading.
    let (s, untouched) = detect_with(MAX_VERTICES, 4, &p);
    assert_eq!((s, untouched), (SmStatus::SM_ERR_MEMORY_BUDGET, true));
}

#[test]
fn a_mesh_beyond_the_memory_budget_gets_a_status_and_nothing_is_written() {
    let mut p = default_sm_params();
    // A tetrahedron costs 4 * 320 + 4 * 96 = 1664 bytes by the documented estimate.
    p.memory_budget = 1663;
    let (s, untouched) = detect_with(4, 4, &p);
    assert_eq!((s, untouched), (SmStatus::SM_ERR_MEMORY_BUDGET, true));
    p.memory_budget = 1664;
    let (s, untouched) = detect_with(4, 4, &p);
    assert_eq!((s, untouched), (SmStatus::SM_ERR_TOO_FEW_VERTICES, true));

    // Embedding, in place: the input is left as it was.
    let (mut pos, idx) = tetra();
    let before = pos.clone();
    p.memory_budget = 100;
    let payload = [0u8; 64];
    let s = unsafe {
        sm_embed(
            pos.as_ptr(),
            4,
            24,
            idx.as_ptr(),
            4,
            b"k".as_ptr(),
            1,
            payload.as_ptr(),
            64,
            &p,
            pos.as_mut_ptr(),
            std::ptr::null_mut(),
        )
    };
    assert_eq!(s, SmStatus::SM_ERR_MEMORY_BUDGET);
    assert_eq!(pos, before);
}

#[test]
fn one_huge_patch_is_refused_by_the_budget_instead_of_exhausting_memory() {
    // A single patch of every vertex: its dense Laplacian alone would be n^2 doubles.
    let (mut p, t) = ellipsoid(1.0, 0.7, 0.5, 30, 40);
    roughen(&mut p, 0.01, 3);
    let mesh = Mesh::new(&p, &t).unwrap();
    let n = p.len();
    let params = Params {
        bits: 1,
        memory_budget: 1 << 24,
        method: SpectralParams {
            patches: 1,
            layers: 1,
            ..SpectralParams::default()
        }
        .into(),
        ..Params::default()
    };
    let err = spectralmark::detect(&mesh, b"key", &params).unwrap_err();
    let Error::MemoryBudget { needed, budget } = err else {
        panic!("expected MemoryBudget, got {err:?}");
    };
    assert_eq!(budget, 1 << 24);
    // The one patch holds (about) the untrimmed vertices: at least half of them.
    assert!(
        needed >= 32 * (n as u64 / 2).pow(2),
        "{needed} for {n} vertices"
    );
    assert!(needed <= 32 * (n as u64).pow(2) + 320 * n as u64 + 256 * t.len() as u64);
    // The same call with the default budget works (1,162 vertices: about 40 MB estimated).
    let found = spectralmark::detect(
        &mesh,
        b"key",
        &Params {
            memory_budget: DEFAULT_MEMORY_BUDGET,
            ..params
        },
    );
    assert!(found.is_ok(), "{found:?}");
}

#[test]
fn mesh_new_refuses_only_beyond_the_maximum() {
    // Mesh::new takes slices, so the limit is tested on the check the FFI also uses: a
    // real 2^26-vertex buffer would take 1.5 GiB. Below it, a large count is accepted.
    let (p, t) = ellipsoid(1.0, 0.7, 0.5, 8, 8);
    assert!(Mesh::new(&p, &t).is_ok());
    let e = Error::MeshTooLarge {
        vertices: MAX_VERTICES + 1,
        triangles: 0,
    };
    assert!(
        e.to_string()
            .contains("at most 67108864 vertices and 134217728 triangles")
    );
}

#[cfg(feature = "formats")]
mod parsers {
    use spectralmark::formats::{Kind, MAX_EMPTY_PLY_RECORDS, parse};

    #[test]
    fn an_off_header_with_a_huge_count_is_an_error_not_an_abort() {
        // Found by reading the code for the fuzz target: Vec::with_capacity(count) aborted.
        for text in [
            "OFF\n18446744073709551615 1 0\n0 0 0\n",
            "OFF\n67108864 1 0\n0 0 0\n",
            "OFF 67108865 0 0\n",
        ] {
            let e = parse(Kind::Off, text.as_bytes()).err().expect(text);
            assert!(e.contains("OFF"), "{e}");
        }
        let e = parse(Kind::Off, b"OFF\n67108865 0 0\n").err().unwrap();
        assert!(e.contains("more than the 67108864"), "{e}");
    }

    #[test]
    fn an_obj_vertex_keyword_followed_by_any_whitespace_is_rewritten() {
        // Found by parse_obj: "v\r 1 2 3" is a vertex to the reader (the keyword is the first
        // whitespace-separated token) but the writer only knew "v " and "v\t", so it skipped
        // that line and shifted every later vertex by one.
        let text = "v 0 0 0\nv\r\r 1 0 0\nv\u{b}0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n";
        let f = parse(Kind::Obj, text.as_bytes()).unwrap();
        assert_eq!(f.positions.len(), 4);
        let moved: Vec<[f64; 3]> = (0..4).map(|i| [i as f64 + 0.5, 2.0, 3.0]).collect();
        let out = f.rewrite(&moved).unwrap();
        let g = parse(Kind::Obj, &out).unwrap();
        assert_eq!(g.positions, moved);
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "v 0.5 2.0 3.0\nv 1.5 2.0 3.0\nv 2.5 2.0 3.0\nv 3.5 2.0 3.0\nf 1 2 3\nf 1 3 4\n"
        );
    }

    #[test]
    fn an_ascii_ply_number_too_large_for_its_type_is_an_error() {
        // Found by parse_ply (ASan run in CI): "-1.456e76" as a `float` read as -inf, which the
        // ASCII writer cannot write back, so the rewritten file did not parse.
        let head = |ty: &str| {
            format!(
                "ply\nformat ascii 1.0\nelement vertex 3\nproperty {ty} x\nproperty {ty} y\n\
                 property {ty} z\nelement face 1\nproperty list uchar int vertex_indices\n\
                 end_header\n0 0 0\n1 0 -1.456e76\n0 1 0\n3 0 1 2\n"
            )
        };
        let e = parse(Kind::Ply, head("float").as_bytes()).err().unwrap();
        assert!(e.contains("vertex 1") && e.contains("'z'"), "{e}");
        // As a double it fits, and the file rewrites and parses back to the same value.
        let f = parse(Kind::Ply, head("double").as_bytes()).unwrap();
        assert_eq!(f.positions[1][2], -1.456e76);
        let g = parse(Kind::Ply, &f.rewrite(&f.positions).unwrap()).unwrap();
        assert_eq!(g.positions, f.positions);
    }

    #[test]
    fn a_ply_count_the_bytes_cannot_hold_is_refused_before_reading() {
        // Found by parse_ply (long run): a binary element without properties costs no bytes
        // per record, so "element vertex 555555555555555555" grew past 7 GB.
        let head = |fmt: &str, n: &str, props: &str| {
            format!("ply\nformat {fmt} 1.0\nelement vertex {n}\n{props}end_header\n").into_bytes()
        };
        let xyz = "property float x\nproperty float y\nproperty float z\n";
        let le = "binary_little_endian";
        let e = parse(Kind::Ply, &head(le, "555555555555555555", ""))
            .err()
            .unwrap();
        assert!(e.contains("more than the limit of 67108864"), "{e}");
        let empty = |n: usize| head(le, "0", &format!("{xyz}element note {n}\n"));
        let e = parse(Kind::Ply, &empty(555555555555555555)).err().unwrap();
        assert!(
            e.contains("555555555555555555 note elements without properties"),
            "{e}"
        );
        // Up to the limit they take no bytes, and rewrite to a file that parses again.
        let e = parse(Kind::Ply, &empty(MAX_EMPTY_PLY_RECORDS + 1))
            .err()
            .unwrap();
        assert!(e.contains("limit of 65536"), "{e}");
        let f = parse(Kind::Ply, &empty(MAX_EMPTY_PLY_RECORDS)).unwrap();
        assert!(parse(Kind::Ply, &f.rewrite(&f.positions).unwrap()).is_ok());
        // Three vertices of 12 bytes: 36 bytes hold them, 35 do not.
        let mut ok = head(le, "3", xyz);
        for i in 0..9u8 {
            ok.extend_from_slice(&f32::from(i).to_le_bytes());
        }
        assert_eq!(parse(Kind::Ply, &ok).unwrap().positions[2], [6.0, 7.0, 8.0]);
        let e = parse(Kind::Ply, &ok[..ok.len() - 1]).err().unwrap();
        assert!(e.contains("at least 12 bytes each, but only 35"), "{e}");
        // A count the text cannot hold.
        let mut text = head("ascii", "3", xyz);
        text.extend_from_slice(b"0 0 0\n1 0 0\n0 1 0");
        assert_eq!(
            parse(Kind::Ply, &text).unwrap().positions[1],
            [1.0, 0.0, 0.0]
        );
        let mut short = head("ascii", "4", xyz);
        short.extend_from_slice(b"0 0 0\n1 0 0\n0 1 0");
        assert!(
            parse(Kind::Ply, &short)
                .err()
                .unwrap()
                .contains("only 17 bytes")
        );
        // The reader merges a second declaration into the first: refused, not half-kept.
        let twice = head(le, "1", &format!("{xyz}element vertex 1\n"));
        let e = parse(Kind::Ply, &twice).err().unwrap();
        assert!(e.contains("declared twice"), "{e}");
    }

    #[test]
    fn a_negative_off_face_size_is_an_error_not_a_panic() {
        let text = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n-1 0 1 2\n";
        let e = parse(Kind::Off, text.as_bytes()).err().unwrap();
        assert!(e.contains("OFF face 0"), "{e}");
        let ok = parse(Kind::Off, b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        assert_eq!(ok.triangles, vec![[0, 1, 2]]);
    }
}

/// Every input a fuzz target once failed on (tests/fuzz-regressions/TARGET/*), through that
/// target's own body and assertions.
#[cfg(feature = "formats")]
#[test]
fn fuzz_regressions_replay_clean() {
    use spectralmark::formats::Kind;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-regressions");
    let mut replayed = 0;
    for target in std::fs::read_dir(&dir).unwrap() {
        let target = target.unwrap().path();
        let name = target.file_name().unwrap().to_str().unwrap().to_owned();
        for input in std::fs::read_dir(&target).unwrap() {
            let data = std::fs::read(input.unwrap().path()).unwrap();
            match name.as_str() {
                "ffi_embed" => harness::ffi_embed(&data),
                "ffi_detect" => harness::ffi_detect(&data),
                "detect_perturbed" => harness::detect_perturbed(&data),
                "parse_obj" => harness::parse_and_rewrite(Kind::Obj, &data),
                "parse_ply" => harness::parse_and_rewrite(Kind::Ply, &data),
                "parse_off" => harness::parse_and_rewrite(Kind::Off, &data),
                "parse_stl" => harness::parse_and_rewrite(Kind::Stl, &data),
                "decode_draco" => harness::decode_draco(&data),
                other => panic!("unknown fuzz target directory {other}"),
            }
            replayed += 1;
        }
    }
    assert!(replayed >= 2, "{replayed} inputs");
}

/// Found by decode_draco: a Draco stream that decodes, but whose re-encoding made libdraco's
/// entropy coder ask for a 6.9 GB table (its symbols as wide as its values). Such a mesh is
/// now refused before the encoder runs, with a message; detection still reads it.
#[cfg(feature = "formats")]
#[test]
fn a_draco_mesh_too_wide_to_encode_again_is_refused_before_the_encoder_runs() {
    use spectralmark::formats::{Kind, parse};
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let data =
        std::fs::read(dir.join("tests/fuzz-regressions/decode_draco/oom-encoder-entropy-table"))
            .unwrap();
    let e = match parse(Kind::Glb, &harness::draco_glb(&data, 0)) {
        Err(e) => e,
        Ok(_) => panic!("count 0 read"),
    };
    // A build made with SPECTRALMARK_NO_DRACO=1 (build.rs) refuses every Draco file.
    if std::env::var_os("SPECTRALMARK_NO_DRACO").is_some_and(|v| v == "1") {
        assert!(e.contains("Draco is not available in this build"), "{e}");
        return;
    }
    let n: usize = e
        .split("decodes to ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let f = parse(Kind::Glb, &harness::draco_glb(&data, n)).unwrap();
    assert_eq!(f.positions.len(), n);
    let moved: Vec<[f64; 3]> = f
        .positions
        .iter()
        .map(|p| [p[0] + 1e-3, p[1], p[2]])
        .collect();
    let e = f.as_written(&moved).unwrap_err();
    assert!(e.contains("more than the re-encoding encodes"), "{e}");
    assert!(f.rewrite(&moved).is_err());
}

/// Found by ffi_embed: Cho's closed loop returned SM_OK with min_margin 0 (bits that do not
/// read back) when a bin could not reach its target on a small mesh. Like the spectral
/// method it now refuses (Unstable); whatever it returns Ok reads back.
#[cfg(feature = "formats")]
#[test]
fn cho_embedding_never_returns_a_payload_that_does_not_read_back() {
    // The fuzzer's bumpy ellipsoid, 119 vertices: 64 bins hold fewer than 2 vertices each.
    let (p, t) = harness::solid(10, 13);
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = Params {
        bits: 4,
        ..Params::cho_mean()
    };
    let payload = [true, true, false, false];
    let (mut ok, mut unstable) = (0, 0);
    for k in 200u8..=218 {
        let key = [k, 192];
        match spectralmark::embed(&mesh, &key, &payload, &params) {
            Ok(e) => {
                assert!(e.report.min_margin >= 1.0, "{:?}", e.report);
                let moved = Mesh::new(&e.positions, &t).unwrap();
                let found = spectralmark::detect(&moved, &key, &params).unwrap();
                assert_eq!(found.bits, payload, "key {key:?}");
                ok += 1;
            }
            Err(Error::Unstable { wrong, bits }) => {
                assert!(wrong >= 1 && bits == 4);
                unstable += 1;
            }
            // A carrier bin with no vertex at all.
            Err(Error::Capacity { .. }) => {}
            Err(e) => panic!("key {key:?}: {e}"),
        }
    }
    // Both outcomes occur on this mesh: the refusal path is exercised.
    assert!(ok > 0 && unstable > 0, "{ok} ok, {unstable} unstable");
}
