//! Generates the C header `include/epithelium.h` from `src/ffi` with cbindgen.
//!
//! The header is written to `$OUT_DIR/epithelium.h` and copied to `include/epithelium.h` when it differs,
//! so the committed header always matches the code it was built from; `tests/header.rs` fails when the
//! committed (git index) version is stale.

use std::path::PathBuf;

fn main() {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=cbindgen.toml");
    println!("cargo:rerun-if-changed=build.rs");
    // The C and C++ integration tests compile with the `cc` crate, which needs the target triple.
    for var in ["TARGET", "HOST"] {
        println!(
            "cargo:rustc-env=EPI_BUILD_{var}={}",
            std::env::var(var).unwrap_or_default()
        );
    }

    let config =
        cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml is readable");
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(dir.join("src/lib.rs"))
        .generate()
        .expect("cbindgen could not generate the header from src/ffi");
    let generated = out.join("epithelium.h");
    bindings.write_to_file(&generated);
    let text = std::fs::read(&generated).expect("generated header is readable");
    let committed = dir.join("include/epithelium.h");
    if std::fs::read(&committed).ok().as_deref() != Some(&text[..]) {
        std::fs::create_dir_all(dir.join("include")).expect("include/ can be created");
        std::fs::write(&committed, &text).expect("include/epithelium.h can be written");
    }
}
