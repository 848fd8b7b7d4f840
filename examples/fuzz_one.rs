//! Runs one fuzz input through a target body and times it: `cargo run --example fuzz_one -- TARGET FILE`.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (name, file) = (&a[1], &a[2]);
    let data = std::fs::read(file).expect("input file");
    let body = epithelium::ffi::fuzzing::TARGETS
        .iter()
        .find(|(n, _)| n == name)
        .expect("a target name")
        .1;
    let t = std::time::Instant::now();
    body(&data);
    println!("{name} {file}: {:.3} s", t.elapsed().as_secs_f64());
}
