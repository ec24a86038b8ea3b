//! Link as a freestanding executable: our own `_start` instead of the C runtime's, and
//! libc only for the `memcpy`/`memset`/`memmove` that compiled Rust code calls.

fn main() {
    println!("cargo:rustc-link-arg-bins=-nostartfiles");
    println!("cargo:rustc-link-arg-bins=-lc");
    println!("cargo:rerun-if-changed=build.rs");
}
