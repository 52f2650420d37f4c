#!/usr/bin/env bash
# Installs what tidal needs at run time on Debian/Ubuntu: a Vulkan driver (Mesa's lavapipe runs
# Vulkan on the CPU when there is no GPU), ffmpeg for video output and tmux for the terminal test.
set -euo pipefail
pkgs=(mesa-vulkan-drivers ffmpeg tmux)
missing=()
for p in "${pkgs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
    echo "setup: ${pkgs[*]} already installed"
    exit 0
fi
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update
$sudo apt-get install -y "${missing[@]}"
