//! Exports of the cdylib: only its own fmi2 functions. rustc exports every `#[no_mangle]`
//! function of every linked crate, so fmi-sys's `callback_log` (the Rust half of its C logger,
//! linked but never called here) would be exported too; `--exclude-libs ALL` keeps the symbols
//! of the linked archives (the dependencies' rlibs) out of the dynamic symbol table, while this
//! crate's own objects, which hold the fmi2 functions, are not archives and stay exported.
//! `tests/exports.rs` reads the table.

fn main() {
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if os == "linux" {
        println!("cargo:rustc-cdylib-link-arg=-Wl,--exclude-libs,ALL");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
