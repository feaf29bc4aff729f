//! Gives the shared library an ELF SONAME on Linux, `libpvfc_capi.so`, so that a program
//! linked against it records that name (not the path it was linked by) and the dynamic
//! loader finds it through the rpath, `LD_LIBRARY_PATH` or the system's directories.
//! Without one, a program linked by the library's path records the build folder's path.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libpvfc_capi.so");
    }
}
