//! Exports of the cdylib: only the fmi2*/fmi3* functions. rustc exports every `#[no_mangle]`
//! function of every linked crate, so fmi-sys's `callback_log` (the Rust half of its C logger,
//! linked but never called here) would be exported too; rustc names it in the anonymous
//! version script it hands the linker. Two ways to hide it, one per linker:
//!
//! - zig's linker (`cargo zigbuild`, the glibc 2.28 build of `../scripts/build-fmu-library`)
//!   rejects `--exclude-libs` but takes a second version script: `exports.map` (`global:
//!   fmi2*; fmi3*; local: callback_log; *;`).
//! - GNU ld refuses a second anonymous version script ("anonymous version tag cannot be
//!   combined with other version tags"), so every other linker (GNU ld, rust-lld) gets
//!   `--exclude-libs ALL`: the symbols of the linked archives (the dependencies' rlibs) stay
//!   out of the dynamic symbol table, while this crate's own objects, which hold the FMI
//!   functions, are not archives and stay exported.
//!
//! Cargo tells a build script the linker it resolved for the target in `RUSTC_LINKER`;
//! cargo-zigbuild sets it to its `zigcc` wrapper. `tests/exports.rs` reads the table of both
//! builds.

fn main() {
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let linker = std::env::var("RUSTC_LINKER").unwrap_or_default();
    let zig = std::path::Path::new(&linker)
        .file_name()
        .is_some_and(|n| n.to_string_lossy().contains("zig"));
    if os == "linux" {
        if zig {
            let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default();
            let map = std::path::Path::new(&dir).join("exports.map");
            println!(
                "cargo:rustc-cdylib-link-arg=-Wl,--version-script={}",
                map.display()
            );
        } else {
            println!("cargo:rustc-cdylib-link-arg=-Wl,--exclude-libs,ALL");
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=exports.map");
    println!("cargo:rerun-if-env-changed=RUSTC_LINKER");
}
