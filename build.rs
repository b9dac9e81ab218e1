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
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if os != "macos" && os != "ios" && os != "windows" {
        // ELF targets (GNU ld, gold, lld and mold all take -soname).
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libspectralmark.so.{soversion}");
    }
}
