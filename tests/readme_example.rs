//! The README's C example compiles as written (C11, warnings as errors) against the generated header,
//! runs, and prints what the README says it prints; a C program written from the README and the header
//! alone (`cpp_tests/c/new_user.c`) passes its checks; the README's two commands exist.

mod common;

use common::*;

fn readme() -> String {
    std::fs::read_to_string(root().join("README.md")).expect("README.md")
}

/// The first fenced block of the given language.
fn block(text: &str, lang: &str) -> String {
    let start = text
        .find(&format!("```{lang}\n"))
        .unwrap_or_else(|| panic!("README has no ```{lang} block"));
    let body = &text[start + lang.len() + 4..];
    body[..body.find("```").expect("closed block")].to_string()
}

#[test]
fn readme_c_example_compiles_and_runs() {
    let dir = scratch("readme_example");
    let src = dir.join("example.c");
    std::fs::write(&src, block(&readme(), "c")).unwrap();
    let b = cc_build(false, &dir);
    let exe = dir.join("example");
    compile_and_link(&b, &[src], &exe, &["-Werror".into(), "-Wpedantic".into()]);
    let (ok, stdout, stderr) = run(&exe, &[]);
    assert!(ok, "{stdout}{stderr}");
    assert!(
        stdout.contains("320 nodes: 80 epithelial, 80 stromal, 160 ghost"),
        "{stdout}"
    );
    assert!(
        stdout.contains("refused: epi_tissue_new_lattice: invalid argument: `ny` = 9"),
        "{stdout}"
    );
}

#[test]
fn c_new_user_program_passes() {
    let dir = scratch("c_new_user");
    let b = cc_build(false, &dir);
    let exe = dir.join("new_user");
    compile_and_link(
        &b,
        &[root().join("cpp_tests/c/new_user.c")],
        &exe,
        &["-Werror".into()],
    );
    let (ok, stdout, stderr) = run(&exe, &[]);
    assert!(ok, "{stdout}{stderr}");
    assert!(stdout.contains(" 0 failed"), "{stdout}");
}

#[test]
fn readme_names_the_two_commands() {
    let r = readme();
    assert!(
        r.contains("bash scripts/test.sh"),
        "README lacks the test command"
    );
    let ci = std::fs::read_to_string(root().join(".ci/run")).unwrap();
    assert!(
        ci.contains("scripts/test.sh"),
        ".ci/run must call the README's test command"
    );
    assert!(
        r.contains("cargo run --release --"),
        "README lacks the main command"
    );
}
