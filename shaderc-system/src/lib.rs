//! Nothing to call: this crate's build script checks for the system's shader-compiler libraries
//! and emits the link flags for them (see build.rs).
