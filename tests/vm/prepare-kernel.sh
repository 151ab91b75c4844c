#!/usr/bin/env bash
# Gets the guest's kernel and builds its out-of-tree modules, once per kernel version:
# Debian's own 6.12 kernel (bookworm-security) as packaged, unpacked into a cache outside
# the work tree, with depmod run over it so that the guest's `modprobe -d` finds every
# module, Debian's and ours. Prints the cache folder of that version on its last line.
#
#   OSTD_VM_CACHE   where downloads and builds are kept (default /var/cache/ostd-vm)
#   OSTD_VM_KERNEL  the kernel ABI to use, e.g. 6.12.118+deb12 (default: the newest
#                   linux-image-6.12.*+deb12-amd64 apt knows)
#
# Nothing is installed on the host: the packages are fetched with `apt-get download` and
# unpacked with dpkg-deb, because installing a kernel image would run the host's
# initramfs and boot-loader hooks for a kernel the host never boots.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
cache=${OSTD_VM_CACHE:-/var/cache/ostd-vm}
mkdir -p "$cache/debs"
exec 9>"$cache/.lock"
flock 9  # one preparation at a time per cache

log() { echo "vm-test: $*" >&2; }

abi=${OSTD_VM_KERNEL:-}
if [ -z "$abi" ]; then
  image=$(apt-cache pkgnames linux-image-6.12. | grep -E '^linux-image-6\.12\.[0-9]+\+deb12-amd64$' |
    sort -V | tail -n 1 || true)
  if [ -n "$image" ]; then
    abi=${image#linux-image-}
    abi=${abi%-amd64}
  else
    # No package lists (an offline machine): the newest kernel already in the cache.
    abi=$(find "$cache" -mindepth 1 -maxdepth 1 -name '6.12.*+deb12-amd64' -printf '%f\n' |
      sort -V | tail -n 1)
    abi=${abi%-amd64}
    [ -n "$abi" ] || { log "apt knows no linux-image-6.12.*+deb12-amd64 and the cache is empty; run apt-get update"; exit 1; }
  fi
fi
kver="$abi-amd64"
dir="$cache/$kver"
# The recipe is part of the key: a change to this script or to the module sources'
# patch rebuilds the folder instead of using what an older recipe made.
recipe=$(cat "$0" "$here/gpio-sim.Kbuild" "$here/backlight.Kbuild" "$here/pwm.Kbuild" |
  sha256sum | cut -c1-16)
if [ -e "$dir/.ready-$recipe" ]; then
  echo "$dir"
  exit 0
fi

log "preparing kernel $kver in $dir (once per version: downloads ~280 MB, builds gpio-sim, arcxcnn_bl and vimc)"
rm -rf "$dir"
mkdir -p "$dir/root" "$dir/src"

if ! version=$(apt-cache show --no-all-versions "linux-image-$kver" 2>/dev/null | sed -n 's/^Version: //p' | head -n 1) ||
  [ -z "$version" ]; then
  version=""
fi
pkgs=("linux-image-$kver" "linux-headers-$kver" "linux-headers-$abi-common" "linux-kbuild-$abi")
missing=()
for p in "${pkgs[@]}" linux-source-6.12; do
  compgen -G "$cache/debs/${p}_*.deb" >/dev/null || missing+=("$p")
done
if ((${#missing[@]})); then
  [ -n "$version" ] || { log "apt does not know linux-image-$kver; run apt-get update"; exit 1; }
  # linux-source-6.12 is one package for every 6.12 ABI: take the image's version of it.
  req=()
  for p in "${missing[@]}"; do req+=("$p=$version"); done
  (cd "$cache/debs" && apt-get download -q -o APT::Sandbox::User=root "${req[@]}" >&2)
fi
for p in "${pkgs[@]}"; do
  deb=$(ls "$cache/debs/${p}_"*.deb | sort -V | tail -n 1)
  dpkg-deb -x "$deb" "$dir/root"
done
src_deb=$(ls "$cache/debs/linux-source-6.12_${version:-}"*.deb 2>/dev/null | sort -V | tail -n 1)
[ -n "$src_deb" ] || src_deb=$(ls "$cache/debs/linux-source-6.12_"*.deb | sort -V | tail -n 1)

# The headers' Makefile includes the common headers by their installed, absolute path.
headers="$dir/root/usr/src/linux-headers-$kver"
sed -i "s#^include /usr/src/#include $dir/root/usr/src/#" "$headers/Makefile"

# Builds the out-of-tree module in folder $1 (its sources and Kbuild or Makefile in it)
# against the headers, with the make variables after $2, and installs $2.ko where the
# guest's modprobe looks. No BTF for our modules: it needs pahole, and no test reads it.
build_module() {
  local build=$1 module=$2
  shift 2
  log "building $module.ko"
  make -s -C "$headers" M="$build" CONFIG_DEBUG_INFO_BTF_MODULES= "$@" modules >&2
  mkdir -p "$dir/root/lib/modules/$kver/extra"
  cp "$build/$module.ko" "$dir/root/lib/modules/$kver/extra/"
}

# A module of the kernel's own sources $3..., unpatched, built with tests/vm/$1.Kbuild.
build_kbuild_module() {
  local build="$dir/build/$1" module=$2
  shift 2
  mkdir -p "$build"
  cp "$@" "$build/"
  cp "$here/${build##*/}.Kbuild" "$build/Kbuild"
  build_module "$build" "$module"
}

# From the kernel source only the files of the modules Debian does not build.
log "unpacking the gpio-sim, backlight, PWM and vimc sources from linux-source-6.12"
dpkg-deb --fsys-tarfile "$src_deb" | tar -xO --wildcards './usr/src/linux-source-6.12.tar.xz' |
  tar -xJ -C "$dir/src" --strip-components=1 \
    linux-source-6.12/drivers/gpio/gpio-sim.c linux-source-6.12/kernel/irq/irq_sim.c \
    linux-source-6.12/drivers/video/backlight/arcxcnn_bl.c \
    linux-source-6.12/drivers/pwm/pwm-pca9685.c \
    linux-source-6.12/drivers/media/test-drivers/vimc

# gpio-sim needs the interrupt simulator, which Debian's kernel leaves out too; both go
# into one module. irq_to_desc() is not exported to modules: generic_handle_irq_safe()
# does the same from the simulator's irq_work.
build="$dir/build/gpio-sim"
mkdir -p "$build"
cp "$dir/src/drivers/gpio/gpio-sim.c" "$build/gpio-sim-core.c"
cp "$dir/src/kernel/irq/irq_sim.c" "$build/irq_sim.c"
grep -q 'handle_simple_irq(irq_to_desc(irqnum));' "$build/irq_sim.c" ||
  { log "irq_sim.c of $kver has changed: the one-line patch no longer applies"; exit 1; }
sed -i 's/handle_simple_irq(irq_to_desc(irqnum));/generic_handle_irq_safe(irqnum);/' "$build/irq_sim.c"
cp "$here/gpio-sim.Kbuild" "$build/Kbuild"
build_module "$build" gpio-sim

# A backlight for the brightness tests: the ArcticSand LED driver of the kernel, unpatched,
# on i2c-stub's simulated SMBus (Debian builds neither it nor any other backlight that
# can be instantiated without a device tree).
build_kbuild_module backlight arcxcnn_bl "$dir/src/drivers/video/backlight/arcxcnn_bl.c"

# A PWM controller for the brightness on a PWM channel: the PCA9685 driver, unpatched, on
# i2c-stub too (Debian's kernel builds no PWM driver that needs no real hardware).
build_kbuild_module pwm pwm-pca9685 "$dir/src/drivers/pwm/pwm-pca9685.c"

# A camera for the libcamera: source: the kernel's virtual media-controller camera vimc,
# unpatched, with its own Makefile (CONFIG_VIDEO_VIMC is not set in Debian's kernel, but
# everything it needs is: mc, videobuf2, v4l2-tpg). libcamera has a pipeline handler for it.
build="$dir/build/vimc"
mkdir -p "$build"
cp "$dir/src/drivers/media/test-drivers/vimc/"*.[ch] "$dir/src/drivers/media/test-drivers/vimc/Makefile" "$build/"
build_module "$build" vimc CONFIG_VIDEO_VIMC=m
/usr/sbin/depmod -b "$dir/root" "$kver"

touch "$dir/.ready-$recipe"
log "kernel $kver ready"
echo "$dir"
