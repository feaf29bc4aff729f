//! Compiles CasADi's C code at -O3. `PVFC_NATIVE=1` adds -march=native, to compare with
//! the Rust side built with `RUSTFLAGS="-C target-cpu=native"` at an equal CPU target.

fn main() {
    let native = std::env::var("PVFC_NATIVE").is_ok_and(|v| v == "1");
    println!("cargo:rerun-if-env-changed=PVFC_NATIVE");
    println!("cargo:rerun-if-changed=c/casadi_kernels.c");
    let mut build = cc::Build::new();
    build
        .file("c/casadi_kernels.c")
        .opt_level(3)
        .warnings(false);
    if native {
        build.flag("-march=native");
    }
    build.compile("casadi_kernels");
}
