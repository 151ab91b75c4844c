#!/usr/bin/env bash
# The host packages `make vm-test` needs, installed only when missing (like `make deps`).
# The guest's kernel is not installed on the host: prepare-kernel.sh downloads and
# unpacks it into the cache, so the host's own boot set-up is never touched.
set -euo pipefail

packages=(
  qemu-system-x86   # the guest, under TCG (no KVM on the build machines)
  busybox-static    # the guest's initramfs: one static binary, no libraries to copy
  kmod              # depmod on the host, modprobe -d in the guest
  cpio xz-utils     # packing the initramfs, unpacking Debian's .ko.xz and source tarball
  make gcc-12 libc6-dev  # the out-of-tree modules (gpio-sim), with the kernel's own compiler
  udev              # udevd in the guest for the libcamera tests: libcamera's device
                    # enumerator lists only the devices udev has initialised, as on the box
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${db:Status-Status}\n' "$p" 2>/dev/null | grep -qx installed || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "make vm-deps: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo=sudo
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get update -q
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
