//! gridray's build script compiles its GLSL with `shaderc`, linked against the Debian/Ubuntu
//! packages libshaderc-dev, glslang-dev and spirv-tools. Debian's libshaderc_combined.a omits
//! glslang, so the glslang and SPIRV-Tools archives are named here, and only for what links
//! shaderc (the build script), not for every binary cargo links. Where they are missing, the build
//! stops here with what to run instead of with a linker error.

use std::path::PathBuf;

/// The archives, in link order; the list is given twice so that the linker resolves the
/// references between glslang's archives whichever way they point.
const LIBS: [&str; 11] = [
    "shaderc_combined",
    "glslang",
    "MachineIndependent",
    "GenericCodeGen",
    "OSDependent",
    "OGLCompiler",
    "HLSL",
    "SPIRV",
    "glslang-default-resource-limits",
    "SPIRV-Tools-opt",
    "SPIRV-Tools",
];

fn main() {
    println!("cargo:rerun-if-env-changed=SHADERC_LIB_DIR");
    let dirs: Vec<PathBuf> = match std::env::var_os("SHADERC_LIB_DIR") {
        Some(d) => vec![d.into()],
        None => vec!["/usr/lib/x86_64-linux-gnu".into(), "/usr/local/lib".into()],
    };
    let find = |lib: &str| {
        dirs.iter()
            .find(|d| d.join(format!("lib{lib}.a")).exists())
            .cloned()
    };
    let missing: Vec<&str> = LIBS.iter().copied().filter(|l| find(l).is_none()).collect();
    if !missing.is_empty() {
        let list: Vec<String> = missing.iter().map(|l| format!("lib{l}.a")).collect();
        eprintln!(
            "\n\ngridray: the shader compiler's libraries are missing ({}, looked in {}).\n\
             Run `scripts/deps.sh` from the gridray checkout (it installs libshaderc-dev, glslang-dev \
             and spirv-tools with apt-get), or set SHADERC_LIB_DIR to a folder holding them.\n\n",
            list.join(", "),
            dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ")
        );
        std::process::exit(1);
    }
    let mut seen = Vec::new();
    for lib in LIBS {
        let dir = find(lib).expect("checked above");
        if !seen.contains(&dir) {
            println!("cargo:rustc-link-search=native={}", dir.display());
            seen.push(dir);
        }
    }
    for _ in 0..2 {
        for lib in LIBS {
            println!("cargo:rustc-link-lib={lib}");
        }
    }
    // glslang and SPIRV-Tools are C++.
    println!("cargo:rustc-link-lib=stdc++");
}
