//! Shared helpers of the integration tests that compile C and C++ against the built library.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The cargo profile folder holding `libepithelium.so` / `.a` (the parent of `deps/`).
pub fn lib_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>")
        .to_path_buf()
}

/// A fresh scratch folder for this test's build products.
pub fn scratch(name: &str) -> PathBuf {
    let d = lib_dir().join("c-tests").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

/// Where Debian's libeigen3-dev puts Eigen.
pub fn eigen_include() -> PathBuf {
    let d = PathBuf::from("/usr/include/eigen3");
    assert!(
        d.join("Eigen/Dense").exists(),
        "Eigen not found at /usr/include/eigen3: install Debian's libeigen3-dev (the README's test command, scripts/test.sh, does it)"
    );
    d
}

/// A `cc` build configured for this target, C or C++.
pub fn cc_build(cpp: bool, out: &Path) -> cc::Build {
    let mut b = cc::Build::new();
    b.cpp(cpp)
        .target(env!("EPI_BUILD_TARGET"))
        .host(env!("EPI_BUILD_HOST"))
        .opt_level(1)
        .debug(false)
        .out_dir(out)
        .cargo_metadata(false)
        .warnings(true)
        .extra_warnings(true)
        .include(root().join("include"));
    if cpp {
        b.std("c++17");
    } else {
        b.std("c11");
    }
    b
}

/// The folder of the shared library that this `cargo test` built: `deps/` of the profile folder (where
/// `cargo test` leaves the cdylib; only `cargo build` also copies it up into the profile folder, and such a
/// copy can be stale), else the profile folder itself.
pub fn cdylib_dir() -> PathBuf {
    let has =
        |d: &Path| d.join("libepithelium.so").exists() || d.join("libepithelium.dylib").exists();
    let deps = lib_dir().join("deps");
    if has(&deps) {
        deps
    } else {
        lib_dir()
    }
}

/// Compiles and links `sources` into the executable `exe` against the shared library, with `extra` flags.
pub fn compile_and_link(build: &cc::Build, sources: &[PathBuf], exe: &Path, extra: &[String]) {
    let lib = cdylib_dir();
    assert!(
        lib.join("libepithelium.so").exists() || lib.join("libepithelium.dylib").exists(),
        "the cdylib is missing from {} and its deps/: cargo builds it with the library",
        lib.display()
    );
    let compiler = build
        .try_get_compiler()
        .expect("a C/C++ compiler (install g++: scripts/test.sh does it)");
    let mut cmd = compiler.to_command();
    cmd.args(sources)
        .args(extra)
        .arg("-o")
        .arg(exe)
        .arg(format!("-L{}", lib.display()))
        .arg("-lepithelium")
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-lm");
    let out = cmd.output().expect("compiler runs");
    assert!(
        out.status.success(),
        "compilation failed: {cmd:?}\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Runs `exe` and returns (success, stdout, stderr).
///
/// The library search path starts with the folder of the cdylib this test linked: cargo's own
/// `LD_LIBRARY_PATH` for tests lists the profile folder first, where a `cargo build` may have left an
/// older copy of the library, and `LD_LIBRARY_PATH` wins over the executable's run path.
pub fn run(exe: &Path, args: &[&str]) -> (bool, String, String) {
    let mut path = cdylib_dir().into_os_string();
    if let Some(old) = std::env::var_os("LD_LIBRARY_PATH") {
        path.push(":");
        path.push(old);
    }
    let out = Command::new(exe)
        .args(args)
        .env("LD_LIBRARY_PATH", path)
        .output()
        .expect("test program runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
