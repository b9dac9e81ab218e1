#[allow(unused_imports)]
use super::{detect::*, embed::*, moments::*, params::*, status::*};
#[allow(unused_imports)]
use crate::{
    AutoPreset, ChoParams, Control, Error, METHODS, Mesh, Method, MethodParams, MomentBasis,
    Params, Progress, SpectralParams, Stage, SurfaceParams, SurfaceSyncParams, Verdict,
};
#[allow(unused_imports)]
use std::ffi::{c_char, c_int, c_void};
#[allow(unused_imports)]
use std::panic::{AssertUnwindSafe, catch_unwind};

#[test]
fn panics_become_a_status() {
    let s = guard(|| panic!("boom"));
    assert_eq!(s, SM_ERR_PANIC);
}

#[test]
fn params_round_trip_and_an_unknown_method_is_refused() {
    let mut p = SmParams::from(&Params::default());
    assert_eq!(p.to_params(), Ok(Params::default()));
    let changed = [
        MethodParams::Spectral(SpectralParams {
            strength: 7.5,
            threshold: 2.5,
            high_band: 0.8,
            alpha: Some(0.12),
            repeats: 3,
            ..SpectralParams::default()
        }),
        MethodParams::Cho(ChoParams {
            strength: 0.1,
            bins: 80,
            ..ChoParams::var()
        }),
        MethodParams::Surface(SurfaceParams {
            wavelength: 0.02,
            max_iterations: 5,
            ..SurfaceParams::default()
        }),
    ];
    for method in METHODS
        .iter()
        .map(|m| m.method.default_params())
        .chain(changed)
    {
        let q = Params {
            bits: 24,
            check_bits: 8,
            memory_budget: 1 << 30,
            method,
        };
        let c = SmParams::from(&q);
        assert_eq!(c.method, q.method.info().c_value);
        assert_eq!(c.to_params(), Ok(q));
    }
    // The header's names are the table's values, appended and never renumbered.
    for (name, method) in [
        (SmMethod::SM_METHOD_SPECTRAL, Method::Spectral),
        (SmMethod::SM_METHOD_CHO_MEAN, Method::ChoMean),
        (SmMethod::SM_METHOD_CHO_VAR, Method::ChoVar),
        (SmMethod::SM_METHOD_SURFACE, Method::Surface),
        (SmMethod::SM_METHOD_SURFACE_SYNC, Method::SurfaceSync),
    ] {
        assert_eq!(name as i32, method.info().c_value);
    }
    assert_eq!(SmParams::from(&Params::surface()).method, 4);
    // An unknown method, or 3 (the decoupled method's, removed): a status, and the
    // outputs untouched.
    let pos = [
        0.0f64, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
    ];
    let idx = [0u32, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3];
    for method in [7, 3] {
        p.method = method;
        let mut bits = [9u8; 64];
        let mut ratios = [-1.0f64; 64];
        let s = unsafe {
            sm_detect(
                pos.as_ptr(),
                4,
                24,
                idx.as_ptr(),
                4,
                b"k".as_ptr(),
                1,
                &p,
                64,
                bits.as_mut_ptr(),
                ratios.as_mut_ptr(),
                std::ptr::null_mut(),
            )
        };
        assert_eq!(s, SM_ERR_INVALID_PARAMETER);
        assert!(bits.iter().all(|&b| b == 9) && ratios.iter().all(|&r| r == -1.0));
    }
}

#[test]
fn the_table_of_methods_is_listed_in_order() {
    assert_eq!(sm_method_count(), METHODS.len());
    for (i, m) in METHODS.iter().enumerate() {
        let mut out = std::mem::MaybeUninit::<SmMethodInfo>::uninit();
        assert_eq!(unsafe { sm_method_info(i, out.as_mut_ptr()) }, SM_OK);
        let out = unsafe { out.assume_init() };
        let name = unsafe { std::ffi::CStr::from_ptr(out.name) };
        assert_eq!(name.to_str().unwrap(), m.name());
        assert_eq!(out.method, m.c_value);
        assert_eq!(out.auto_preset != 0, m.auto_preset == AutoPreset::Ladder);
    }
    let mut untouched = SmMethodInfo {
        name: std::ptr::null(),
        method: -5,
        description: std::ptr::null(),
        auto_preset: 9,
        repeats: 9,
        check_bits: 9,
    };
    assert_eq!(
        unsafe { sm_method_info(METHODS.len(), &mut untouched) },
        SM_ERR_BAD_COUNT
    );
    assert_eq!(untouched.method, -5);
    assert_eq!(
        unsafe { sm_method_info(0, std::ptr::null_mut()) },
        SM_ERR_NULL_POINTER
    );
}

#[test]
fn the_struct_size_is_checked_and_older_layouts_get_defaults() {
    let d = SmParams::from(&Params::default());
    assert_eq!(d.struct_size as usize, size_of::<SmParams>());
    // 0.2 appended the surface-sync method's three fields to 0.1's layout.
    assert_eq!(
        PARAMS_SIZE_0_1 + 3 * size_of::<f64>(),
        size_of::<SmParams>(),
        "0.2 is the current layout"
    );
    // A 0.1 caller's struct: its bytes read, the appended fields at their defaults.
    let mut old = vec![0u8; PARAMS_SIZE_0_1];
    let out = old.as_mut_ptr() as *mut SmParams;
    assert_eq!(
        unsafe { sm_params_default_sized(out, PARAMS_SIZE_0_1) },
        SM_OK
    );
    let back = unsafe { read_sm_params(old.as_ptr() as *const SmParams) }.unwrap();
    assert_eq!(back.sync_margin, SurfaceSyncParams::default().margin);
    assert_eq!(back.sync_filter, SurfaceSyncParams::default().filter);
    assert_eq!(back.bits, 64);
    // Written: exactly the size given, refused for a size no layout has.
    let mut raw = vec![0xA5u8; size_of::<SmParams>() + 32];
    let out = raw.as_mut_ptr() as *mut SmParams;
    let n = size_of::<SmParams>();
    assert_eq!(unsafe { sm_params_default_sized(out, n) }, SM_OK);
    assert!(raw[n..].iter().all(|&b| b == 0xA5));
    assert_eq!(
        unsafe { read_sm_params(raw.as_ptr() as *const SmParams) }.map(|p| p.bits),
        Ok(64)
    );
    for bad in [0, 8, n - 8, n + 8, 1 << 20] {
        let mut raw = vec![0xA5u8; n + 32];
        let out = raw.as_mut_ptr() as *mut SmParams;
        assert_eq!(
            unsafe { sm_params_default_sized(out, bad) },
            SM_ERR_PARAMS_STRUCT
        );
        assert_eq!(
            unsafe { sm_params_auto_sized(5000, 64, out, bad) },
            SM_ERR_PARAMS_STRUCT
        );
        assert!(raw.iter().all(|&b| b == 0xA5));
        let mut p = d;
        p.struct_size = bad as u32;
        assert_eq!(
            unsafe { read_sm_params(&p) }.err(),
            Some(SM_ERR_PARAMS_STRUCT)
        );
    }
    let mut p = d;
    p.reserved = 1;
    assert_eq!(
        unsafe { read_sm_params(&p) }.err(),
        Some(SM_ERR_PARAMS_STRUCT)
    );
    // Older layouts than the current one: cpp-tests/abi_grown.c against a build with
    // the feature abi-grown-test.
    assert!(PARAMS_SIZES.iter().all(|&s| s >= PARAMS_SIZE_0_1));
}

#[test]
fn the_header_constants_are_the_library_values() {
    let header = include_str!("../../include/spectralmark.h");
    for (name, value) in [
        ("SM_DEFAULT_CHECK_BITS", SM_DEFAULT_CHECK_BITS),
        (
            "SM_DETECT_ANY_MAX_PAYLOAD_BITS",
            SM_DETECT_ANY_MAX_PAYLOAD_BITS,
        ),
    ] {
        assert!(
            header.contains(&format!("#define {name} {value}\n")),
            "include/spectralmark.h (cbindgen.toml) must define {name} as {value}"
        );
    }
    assert_eq!(SM_DEFAULT_CHECK_BITS, crate::verdict::DEFAULT_CHECK_BITS);
    // Every reading of key-only detection fits the payload buffer it demands.
    let most = crate::key_only_plan()
        .iter()
        .map(|p| p.bits - p.check_bits)
        .max();
    assert_eq!(most, Some(SM_DETECT_ANY_MAX_PAYLOAD_BITS));
}

#[test]
fn the_defaults_refuse_bad_outputs_and_write_nothing() {
    let pos = [
        0.0f64, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
    ];
    let idx = [0u32, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3];
    let key = b"k";
    let mut out = [-7.0f64; 12];
    let (mut method, mut carriers) = (-5i32, 9usize);
    let payload = [1u8; 48];
    let embed = |payload: *const u8, bits: usize, out: *mut f64, m: *mut i32, c: *mut usize| unsafe {
        sm_embed_recommended(
            pos.as_ptr(),
            4,
            24,
            idx.as_ptr(),
            4,
            key.as_ptr(),
            1,
            payload,
            bits,
            out,
            std::ptr::null_mut(),
            m,
            c,
            std::ptr::null_mut(),
        )
    };
    let (o, m, c) = (
        out.as_mut_ptr(),
        &mut method as *mut i32,
        &mut carriers as *mut usize,
    );
    assert_eq!(
        embed(payload.as_ptr(), 48, std::ptr::null_mut(), m, c),
        SM_ERR_NULL_POINTER
    );
    assert_eq!(embed(std::ptr::null(), 48, o, m, c), SM_ERR_NULL_POINTER);
    assert_eq!(embed(payload.as_ptr(), 0, o, m, c), SM_ERR_PAYLOAD_LENGTH);
    let two = [2u8; 4];
    assert_eq!(embed(two.as_ptr(), 4, o, m, c), SM_ERR_INVALID_PARAMETER);
    // A tetrahedron carries nothing: every method is passed over, the first's status.
    assert_eq!(
        embed(payload.as_ptr(), 48, o, m, c),
        SM_ERR_TOO_FEW_VERTICES
    );
    assert!(out.iter().all(|&x| x == -7.0) && method == -5 && carriers == 9);

    let mut bits = [9u8; 64];
    let mut readings = 7usize;
    let mut det = SmDetection {
        verdict: SmVerdict::SM_VERDICT_FOUND,
        check: 5,
        score: -1.0,
        p_score: -1.0,
        p_false: -1.0,
        min_margin: -1.0,
        payload_bits: 999,
    };
    let before = det;
    let r = &mut readings as *mut usize;
    let detect = |cap: usize, b: *mut u8, d: *mut SmDetection| unsafe {
        sm_detect_any(
            pos.as_ptr(),
            4,
            24,
            idx.as_ptr(),
            4,
            key.as_ptr(),
            1,
            cap,
            b,
            d,
            m,
            r,
        )
    };
    let (b, d) = (bits.as_mut_ptr(), &mut det as *mut SmDetection);
    assert_eq!(detect(64, std::ptr::null_mut(), d), SM_ERR_NULL_POINTER);
    assert_eq!(detect(64, b, std::ptr::null_mut()), SM_ERR_NULL_POINTER);
    assert_eq!(detect(0, b, d), SM_ERR_BUFFER_TOO_SMALL);
    assert_eq!(detect(0, std::ptr::null_mut(), d), SM_ERR_BUFFER_TOO_SMALL);
    assert_eq!(detect(63, b, d), SM_ERR_BUFFER_TOO_SMALL);
    assert_eq!(detect(64, b, d), SM_ERR_TOO_FEW_VERTICES);
    assert!(bits.iter().all(|&x| x == 9) && det == before && readings == 7);
}

#[test]
fn every_status_has_a_message() {
    for s in 0..=SM_ERR_PERCEPTUAL_BUDGET as c_int {
        let m = unsafe { std::ffi::CStr::from_ptr(sm_status_message(s)) };
        assert_ne!(m.to_str().unwrap(), "unknown status");
    }
}

/// rocker-arm (data/meshes), through tobj: positions as a flat xyz array, triangles as indices.
fn rocker_arm() -> (Vec<f64>, Vec<u32>) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/meshes/rocker-arm.obj");
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(path, &opts).expect("rocker-arm.obj");
    let (mut pos, mut idx) = (Vec::new(), Vec::new());
    for m in models {
        let base = (pos.len() / 3) as u32;
        pos.extend(m.mesh.positions.iter().map(|&x| x as f64));
        idx.extend(m.mesh.indices.iter().map(|&i| base + i));
    }
    (pos, idx)
}

#[test]
fn explicit_parameters_keep_their_results_and_null_is_the_defaults() {
    let (pos, idx) = rocker_arm();
    let (nv, nt) = (pos.len() / 3, idx.len() / 3);
    let triples: Vec<[f64; 3]> = pos.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let tris: Vec<[u32; 3]> = idx.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let mesh = Mesh::new(&triples, &tris).unwrap();
    let key = b"front door";
    let bits48: Vec<bool> = (0..48)
        .map(|i| (0x5a17c0ffee20u64 >> (47 - i)) & 1 == 1)
        .collect();
    let bytes48: Vec<u8> = bits48.iter().map(|&b| b as u8).collect();
    let flat = |p: &[[f64; 3]]| p.iter().flatten().copied().collect::<Vec<f64>>();
    let embed = |params: *const SmParams, payload: &[u8], out: &mut Vec<f64>| unsafe {
        sm_embed(
            pos.as_ptr(),
            nv,
            24,
            idx.as_ptr(),
            nt,
            key.as_ptr(),
            key.len(),
            payload.as_ptr(),
            payload.len(),
            params,
            out.as_mut_ptr(),
            std::ptr::null_mut(),
        )
    };

    // Explicit parameters (the paper's preset): exactly the Rust API's embed and detect, as in
    // ABI major 0.
    let p = SmParams::from(&Params::default());
    let bits64: Vec<u8> = (0..64)
        .map(|i| ((0x5a17c0ffee2009d2u64 >> (63 - i)) & 1) as u8)
        .collect();
    let mut paper = vec![0.0; pos.len()];
    assert_eq!(embed(&p, &bits64, &mut paper), SM_OK);
    let payload64: Vec<bool> = bits64.iter().map(|&b| b == 1).collect();
    let rust = crate::embed(&mesh, key, &payload64, &Params::default()).unwrap();
    assert_eq!(
        paper,
        flat(&rust.positions),
        "explicit parameters: the Rust API's output"
    );
    let mut read = [9u8; 64];
    let status = unsafe {
        sm_detect(
            paper.as_ptr(),
            nv,
            24,
            idx.as_ptr(),
            nt,
            key.as_ptr(),
            key.len(),
            &p,
            64,
            read.as_mut_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
        )
    };
    assert_eq!(status, SM_OK);
    assert_eq!(read.to_vec(), bits64);

    // NULL: the library's defaults, exactly sm_embed_recommended's output.
    let mut defaults = vec![0.0; pos.len()];
    assert_eq!(embed(std::ptr::null(), &bytes48, &mut defaults), SM_OK);
    let chosen = crate::embed_recommended(&mesh, key, &bits48, &Control::default()).unwrap();
    assert_eq!(
        defaults,
        flat(&chosen.embedding.positions),
        "NULL: sm_embed_recommended"
    );
    assert_ne!(defaults, paper);

    let detect_key = |payload_bits: usize, capacity: usize, out: &mut [u8], d: &mut SmDetection| unsafe {
        sm_detect_key(
            defaults.as_ptr(),
            nv,
            24,
            idx.as_ptr(),
            nt,
            key.as_ptr(),
            key.len(),
            payload_bits,
            capacity,
            out.as_mut_ptr(),
            d,
            std::ptr::null_mut(),
            std::ptr::null_mut(),
        )
    };
    let blank = SmDetection {
        verdict: SmVerdict::SM_VERDICT_NOT_FOUND,
        check: 7,
        score: -1.0,
        p_score: -1.0,
        p_false: -1.0,
        min_margin: -1.0,
        payload_bits: 999,
    };
    // With the key alone, any length (sm_detect_verdict with NULL) and 48 bits known.
    let mut found = [9u8; 64];
    let mut d = blank;
    let status = unsafe {
        sm_detect_verdict(
            defaults.as_ptr(),
            nv,
            24,
            idx.as_ptr(),
            nt,
            key.as_ptr(),
            key.len(),
            std::ptr::null(),
            64,
            found.as_mut_ptr(),
            std::ptr::null_mut(),
            &mut d,
        )
    };
    assert_eq!(status, SM_OK);
    assert_eq!(d.verdict, SmVerdict::SM_VERDICT_FOUND);
    assert_eq!((d.payload_bits, &found[..48]), (48, &bytes48[..]));
    let any_p_false = d.p_false;
    let mut found = [9u8; 64];
    let mut d = blank;
    assert_eq!(detect_key(48, 64, &mut found, &mut d), SM_OK);
    assert_eq!(d.verdict, SmVerdict::SM_VERDICT_FOUND);
    assert_eq!((d.payload_bits, &found[..48]), (48, &bytes48[..]));
    assert!(
        d.p_false < any_p_false,
        "fewer readings: {} vs {any_p_false}",
        d.p_false
    );
    // Another length is not this mark (64 bits live in 96 carriers, this mark in 80).
    let mut d = blank;
    assert_eq!(detect_key(64, 64, &mut found, &mut d), SM_OK);
    assert_eq!(
        (d.verdict, d.p_false),
        (SmVerdict::SM_VERDICT_NOT_FOUND, 1.0)
    );
    // A buffer shorter than the length: refused before any work, nothing written.
    let mut short = [9u8; 64];
    let mut d = blank;
    assert_eq!(
        detect_key(48, 47, &mut short, &mut d),
        SM_ERR_BUFFER_TOO_SMALL
    );
    assert_eq!((short, d.payload_bits, d.check), ([9u8; 64], 999, 7));
    // sm_detect gives no verdict: without parameters it has nothing to read.
    let status = unsafe {
        sm_detect(
            defaults.as_ptr(),
            nv,
            24,
            idx.as_ptr(),
            nt,
            key.as_ptr(),
            key.len(),
            std::ptr::null(),
            64,
            short.as_mut_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
        )
    };
    assert_eq!(status, SM_ERR_NULL_POINTER);
    assert_eq!(short, [9u8; 64]);
}
