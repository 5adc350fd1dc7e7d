#!/usr/bin/env bash
# Installs what bundlebake needs on Debian 12 / Ubuntu 22.04+: the Vulkan
# loader, Mesa's drivers (lavapipe, the CPU Vulkan device, included), the
# validation layers, and the static shaderc, glslang and SPIRV-Tools
# libraries that build.rs links. Rust itself comes from rustup if missing.
set -euo pipefail

packages=(
  build-essential pkg-config
  mesa-vulkan-drivers libvulkan1 libvulkan-dev vulkan-validationlayers vulkan-tools
  libshaderc-dev glslang-dev spirv-tools
)

if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}"
fi

# Node.js runs the Khronos glTF validator in CI.
if ! command -v npm >/dev/null 2>&1; then
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq nodejs npm
fi

if ! command -v cargo >/dev/null 2>&1; then
  if [ -x "$HOME/.cargo/bin/cargo" ]; then
    echo "cargo is in ~/.cargo/bin: add it to PATH (source ~/.cargo/env)" >&2
  else
    curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --profile minimal
    echo "installed Rust: run 'source ~/.cargo/env' or open a new shell" >&2
  fi
fi
