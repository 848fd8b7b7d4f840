//! Builds the C++ harness (`cpp_tests/`, Eigen, the RAII wrapper) with the `cc` crate against the built
//! library and the committed header, runs it, and fails on any failed check.

mod common;

use common::*;

#[test]
fn cpp_harness_passes() {
    let dir = scratch("cpp_harness");
    let mut b = cc_build(true, &dir);
    b.include(root().join("cpp_tests"))
        .include(root().join("bindings/cpp"));
    let eigen = format!("-isystem{}", eigen_include().display());
    let mut sources: Vec<_> = std::fs::read_dir(root().join("cpp_tests"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "cpp"))
        .collect();
    sources.sort();
    assert!(
        sources.len() >= 2,
        "cpp_tests/ holds main.cpp and the tests"
    );
    let exe = dir.join("harness");
    compile_and_link(
        &b,
        &sources,
        &exe,
        &[eigen, "-Wpedantic".into(), "-pthread".into()],
    );
    let (ok, stdout, stderr) = run(&exe, &[]);
    print!("{stdout}");
    eprint!("{stderr}");
    assert!(ok, "the C++ harness reported failures:\n{stdout}\n{stderr}");
    let last = stdout
        .lines()
        .rev()
        .find(|l| l.contains("passed"))
        .unwrap_or("");
    assert!(
        last.ends_with(" 0 failed") && !last.contains(" 0 passed"),
        "{last}"
    );
}
