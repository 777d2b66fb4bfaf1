#!/usr/bin/env bash
# Installs the Debian packages vvplan needs when they are missing (as root), otherwise says exactly
# what to install. open3d 0.19/0.20 (also open3d-cpu) links libusb-1.0.so.0.
set -euo pipefail
missing=()
if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
  missing+=(libusb-1.0-0)
fi
if [[ ${#missing[@]} -eq 0 ]]; then
  exit 0
fi
if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null 2>&1; then
  echo "installing system packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "vvplan needs the system packages: ${missing[*]}" >&2
  echo "install them with: sudo apt-get install -y ${missing[*]}" >&2
  exit 1
fi
