//! The committed header must be what the build generates: `build.rs` writes the cbindgen output to
//! `$OUT_DIR/epithelium.h`; this test compares it with `include/epithelium.h` as committed (the git index).

use std::process::Command;

const GENERATED: &str = include_str!(concat!(env!("OUT_DIR"), "/epithelium.h"));

#[test]
fn committed_header_matches_generated() {
    let root = env!("CARGO_MANIFEST_DIR");
    let in_git = Command::new("git")
        .args(["-C", root, "rev-parse", "--is-inside-work-tree"])
        .output()
        .is_ok_and(|o| o.status.success());
    if in_git {
        let out = Command::new("git")
            .args(["-C", root, "show", ":include/epithelium.h"])
            .output()
            .expect("git show runs");
        assert!(
            out.status.success(),
            "include/epithelium.h is not committed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let committed = String::from_utf8(out.stdout).expect("header is UTF-8");
        assert!(
            committed == GENERATED,
            "include/epithelium.h in git differs from what cbindgen generates from src/ffi: \
             build, then `git add include/epithelium.h`"
        );
    } else {
        eprintln!("not a git checkout: comparing with the working-tree header only");
    }
    let on_disk =
        std::fs::read_to_string(format!("{root}/include/epithelium.h")).expect("header readable");
    assert_eq!(
        on_disk, GENERATED,
        "include/epithelium.h on disk differs from the generated header"
    );
}

#[test]
fn header_declares_the_abi_contract() {
    for name in [
        "epi_abi_version",
        "epi_version",
        "epi_last_error",
        "epi_params_default",
        "epi_params_set",
        "epi_params_get",
        "epi_tissue_new_lattice",
        "epi_tissue_new",
        "epi_tissue_free",
        "epi_tissue_len",
        "epi_tissue_time",
        "epi_tissue_positions",
        "epi_tissue_kinds",
        "epi_tissue_ids",
        "epi_tissue_set_positions",
        "EPI_OK",
        "EPI_ERR_NULL",
        "EPI_ERR_INVALID_ARGUMENT",
        "EPI_ERR_BUFFER_TOO_SMALL",
        "EPI_ERR_NUMERICAL",
        "EPI_ERR_GEOMETRY",
        "EPI_ERR_CALLBACK",
        "EPI_ERR_IO",
        "EPI_ERR_PANIC",
        "EPI_GHOST 0",
        "EPI_STROMAL 1",
        "EPI_EPITHELIAL 2",
        "typedef struct epi_tissue epi_tissue",
    ] {
        assert!(GENERATED.contains(name), "header lacks `{name}`");
    }
}
