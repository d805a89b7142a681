#!/usr/bin/env bash
# Installs the system packages gridray needs on Debian/Ubuntu, only those that are missing:
#   - the Vulkan loader, Mesa's lavapipe (software Vulkan) and the Khronos validation layers;
#   - shaderc, glslang and SPIRV-Tools static libraries, which build.rs links to compile glsl/;
#   - a TrueType font for the labels of sweep and scaling plots;
#   - Intel Embree 3 (libembree-dev), the CPU peer behind the cargo feature `embree`.
# Safe to run repeatedly: with everything present it does nothing.
set -euo pipefail
packages=(libvulkan1 mesa-vulkan-drivers vulkan-validationlayers libshaderc-dev glslang-dev spirv-tools fonts-dejavu-core libembree-dev)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ]; then sudo=(); elif command -v sudo >/dev/null; then sudo=(sudo); else
    echo "gridray: missing packages ${missing[*]}; run as root or install them" >&2; exit 1
  fi
  echo "gridray: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# Newer glslang releases (Ubuntu 24.04) dropped the OGLCompiler and HLSL stub archives that
# .cargo/config.toml names for older ones (Debian 12); an empty archive keeps one link line for both.
libdir=/usr/lib/x86_64-linux-gnu
for stub in OGLCompiler HLSL; do
  if [ ! -e "$libdir/lib$stub.a" ] && [ ! -e "/usr/local/lib/lib$stub.a" ]; then
    if [ "$(id -u)" -eq 0 ]; then ar rcs "/usr/local/lib/lib$stub.a"; else sudo ar rcs "/usr/local/lib/lib$stub.a"; fi
  fi
done
