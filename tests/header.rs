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

/// Every name the header declares is the library's: macros `EPI_*` (and the include guard), types and
/// functions `epi_*`. cbindgen sees every `pub` item of the crate, so a public Rust constant elsewhere
/// (a plot's image size, a histogram bin) would otherwise land in the C namespace of every includer.
#[test]
fn header_declares_only_prefixed_names() {
    let mut names = Vec::new();
    let mut in_comment = false;
    for line in GENERATED.lines() {
        let t = line.trim();
        if in_comment {
            in_comment = !t.contains("*/");
            continue;
        }
        if t.starts_with("/*") {
            in_comment = !t.contains("*/");
            continue;
        }
        let ident = |s: &str| -> String {
            s.trim_matches(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .to_string()
        };
        if let Some(rest) = t.strip_prefix("#define ") {
            names.push(("macro", ident(rest.split_whitespace().next().unwrap_or(""))));
        } else if t.starts_with("typedef ") && t.ends_with(';') {
            let name = match t.find("(*") {
                Some(k) => ident(&t[k + 2..t[k..].find(')').map_or(t.len(), |e| k + e)]),
                None => ident(t.split_whitespace().last().unwrap_or("")),
            };
            names.push(("type", name));
        } else if t.starts_with("} ") && t.ends_with(';') {
            names.push(("type", ident(&t[2..])));
        } else if !line.starts_with([' ', '#', '}', '{'])
            && !t.starts_with("typedef")
            && !t.starts_with("extern")
            && t.contains('(')
        {
            let head = &t[..t.find('(').unwrap()];
            names.push((
                "function",
                ident(head.split_whitespace().last().unwrap_or("")),
            ));
        }
    }
    let count = |kind: &str| names.iter().filter(|(k, _)| *k == kind).count();
    // The parse found the declarations (not vacuous): the ABI has dozens of functions and macros.
    assert!(
        count("function") > 40 && count("macro") > 10 && count("type") > 5,
        "{names:?}"
    );
    let foreign: Vec<_> = names
        .iter()
        .filter(|(kind, n)| match *kind {
            "macro" => !(n.starts_with("EPI_") || n == "EPITHELIUM_H"),
            _ => !n.starts_with("epi_"),
        })
        .collect();
    assert!(
        foreign.is_empty(),
        "names without the library's prefix in the header: {foreign:?}"
    );
}
