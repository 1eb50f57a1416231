//! Exports of the cdylib: only the fmi2*/fmi3* functions. rustc exports every `#[no_mangle]`
//! function of every linked crate, so fmi-sys's `callback_log` (the Rust half of its C logger,
//! linked but never called here) would be exported too. The linker version script
//! `exports.map` (`global: fmi2*; fmi3*; local: *;`) hides every other name. A version script,
//! unlike `--exclude-libs ALL`, is understood by both GNU ld and the lld inside zig that
//! `cargo zigbuild` uses for the glibc 2.28 build (`../scripts/build-fmu-library`).
//! `tests/exports.rs` reads the table.

fn main() {
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default();
    let map = std::path::Path::new(&dir).join("exports.map");
    if os == "linux" {
        println!(
            "cargo:rustc-cdylib-link-arg=-Wl,--version-script={}",
            map.display()
        );
    }
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=exports.map");
}
