//! Gives the C library (the cdylib) its SONAME, `libspectralmark.so.<ABI major>`, the major
//! version read from abi/SOVERSION: a program linked against it records that name, and a
//! release that breaks the ABI (abi/README.md) bumps the number so that old programs refuse
//! to load it instead of misbehaving. The CMake package installs the file as
//! libspectralmark.so.<version> with the links libspectralmark.so.<ABI major> and
//! libspectralmark.so.
fn main() {
    println!("cargo:rerun-if-changed=abi/SOVERSION");
    println!("cargo:rerun-if-changed=build.rs");
    let soversion = std::fs::read_to_string("abi/SOVERSION").expect("abi/SOVERSION");
    let soversion = soversion.trim();
    assert!(
        !soversion.is_empty() && soversion.bytes().all(|b| b.is_ascii_digit()),
        "abi/SOVERSION must hold one number, not {soversion:?}"
    );
    draco();
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if os != "macos" && os != "ios" && os != "windows" {
        // ELF targets (GNU ld, gold, lld and mold all take -soname).
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libspectralmark.so.{soversion}");
    }
}

/// The glTF reader's Draco codec (`KHR_draco_mesh_compression`): csrc/draco_shim.cc over the
/// system's libdraco (Debian's libdraco-dev), built when the `formats` feature is on and the
/// library's headers are found (in `DRACO_INCLUDE_DIR`, else /usr/include or /usr/local/include;
/// `DRACO_LIB_DIR` for the library). Without them the build goes on with the cfg `has_draco`
/// unset, and a Draco file is refused as "not available in this build".
/// `SPECTRALMARK_NO_DRACO=1` builds without it on purpose (what the tests of that case use).
fn draco() {
    println!("cargo::rustc-check-cfg=cfg(has_draco)");
    println!("cargo:rerun-if-changed=csrc/draco_shim.cc");
    println!("cargo:rerun-if-env-changed=SPECTRALMARK_NO_DRACO");
    println!("cargo:rerun-if-env-changed=DRACO_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=DRACO_LIB_DIR");
    if std::env::var_os("CARGO_FEATURE_FORMATS").is_none()
        || std::env::var_os("SPECTRALMARK_NO_DRACO").is_some_and(|v| v == "1")
    {
        return;
    }
    let include = std::env::var_os("DRACO_INCLUDE_DIR")
        .map(std::path::PathBuf::from)
        .into_iter()
        .chain(["/usr/include", "/usr/local/include"].map(std::path::PathBuf::from))
        .find(|d| d.join("draco/compression/decode.h").is_file());
    let Some(include) = include else {
        println!(
            "cargo:warning=libdraco's headers not found (Debian: apt install libdraco-dev): Draco glTF files will not be read"
        );
        return;
    };
    println!(
        "cargo:rerun-if-changed={}",
        include.join("draco/draco_features.h").display()
    );
    let mut build = cc::Build::new();
    build
        .cpp(true)
        .std("c++17")
        .file("csrc/draco_shim.cc")
        .include(&include)
        .warnings(false);
    if let Err(e) = build.try_compile("spectralmark_draco") {
        println!(
            "cargo:warning=the Draco shim did not compile ({e}): Draco glTF files will not be read"
        );
        return;
    }
    if let Some(dir) = std::env::var_os("DRACO_LIB_DIR") {
        println!(
            "cargo:rustc-link-search=native={}",
            std::path::Path::new(&dir).display()
        );
    }
    println!("cargo:rustc-link-lib=dylib=draco");
    println!("cargo:rustc-cfg=has_draco");
}
