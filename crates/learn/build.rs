//! Lets this crate's tests and benches find libtorch at run time without `LD_LIBRARY_PATH`.
fn main() {
    println!("cargo::rerun-if-env-changed=LIBTORCH");
    if let Ok(dir) = std::env::var("LIBTORCH") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}/lib");
    }
}
