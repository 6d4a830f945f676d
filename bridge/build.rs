//! Points rosrust's message generator at the `.msg` files vendored in `msg/`, so the
//! bridge builds without a ROS installation (the definitions are ROS 1's, frozen).

fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    println!("cargo:rustc-env=ROSRUST_MSG_PATH={dir}/msg");
    println!("cargo:rerun-if-changed=msg");
    println!("cargo:rerun-if-changed=build.rs");
}
