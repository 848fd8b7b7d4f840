//! Replays the committed fuzz corpus (`fuzz/corpus/<target>/`) through the fuzz target bodies
//! (`epithelium::ffi::fuzzing`), the same code `cargo +nightly fuzz run <target>` drives, so that every
//! input the fuzzers kept, and every crash they found (kept as a regression input), runs in `cargo test`.

use epithelium::ffi::fuzzing::TARGETS;

#[test]
fn committed_fuzz_corpus_replays_cleanly() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus");
    for (name, body) in TARGETS {
        let dir = root.join(name);
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        assert!(
            files.len() >= 5,
            "{}: the corpus of `{name}` is missing",
            dir.display()
        );
        for f in &files {
            let data = std::fs::read(f).unwrap();
            let r = std::panic::catch_unwind(|| body(&data));
            assert!(r.is_ok(), "fuzz target `{name}` fails on {}", f.display());
        }
        eprintln!("{name}: {} inputs replayed", files.len());
    }
}
