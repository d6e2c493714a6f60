//! Adds an rpath to MuJoCo's shared library so `sinew` and its tests find it at run time.
use std::path::Path;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let dir = std::env::var("MUJOCO_DYNAMIC_LINK_DIR").expect(
        "MUJOCO_DYNAMIC_LINK_DIR is unset: run cargo from inside the repository (its .cargo/config.toml sets it)",
    );
    let so = Path::new(&dir).join("libmujoco.so");
    if !so.exists() {
        panic!(
            "{} not found: run `scripts/setup-mujoco.sh` first",
            so.display()
        );
    }
    println!("cargo::rerun-if-changed={}", so.display());
    println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
}
