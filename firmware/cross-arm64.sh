#!/bin/bash
# The arm64 ostd package (for the rpi4 image) and the arm64 unit tests, cross-compiled on
# this amd64 machine and run under qemu-user:
#
#   firmware/cross-arm64.sh deb OUT_DIR      # OUT_DIR/ostd_<version>_arm64.deb, checked
#   firmware/cross-arm64.sh test BUILD_DIR   # the tests built in BUILD_DIR and run by ctest
#   firmware/cross-arm64.sh chroot -         # only the chroot (both make it when missing)
#
# Why a chroot: the host cannot hold the arm64 -dev packages beside its own (apt removes
# the amd64 libopencv-dev to install libopencv-dev:arm64), and compiling under qemu-user
# is many times slower than cross-compiling. So an amd64 Debian 12 chroot, made by
# mmdebstrap with arm64 as a second dpkg architecture, holds Debian's cross compiler
# (crossbuild-essential-arm64) and the build dependencies as :arm64 from Debian's archive
# (the bookworm-backports ones, $OSTD_BACKPORTS, pinned by name as `make deps` pins them
# on a development machine). The package is made there by `dpkg-buildpackage -a arm64`
# (Debian's own cross build), the tests by CMake with the cross compiler; arm64 programs
# (the tests, the fixture generators, gtest's test discovery) run through qemu-user's
# binfmt_misc entry, which `make image-deps` registers with the F flag, so that it works
# inside the chroot too.
#
# The chroot is kept in $OSTD_CROSS_CACHE (default /var/cache/ostd-cross), outside the
# work tree, keyed by its package lists: it is made again only when they change. The
# downloaded packages are kept there too, across keys. Runs as root (mmdebstrap's root
# mode, chroot, mounts in a mount namespace of its own that vanish with the command).
set -euo pipefail
usage() { echo "usage: $0 deb OUT_DIR | test BUILD_DIR" >&2; exit 2; }
[ $# -eq 2 ] || usage
what=$1; out=$2
case $what in deb|test|chroot) ;; *) usage ;; esac
here=$(cd "$(dirname "$0")" && pwd); src=$(cd "$here/.." && pwd)
fail() { echo "cross-arm64: $*" >&2; exit 1; }
[ "$(id -u)" -eq 0 ] || fail "must run as root (mmdebstrap, chroot and mounts; make uses sudo)"
# Without qemu-user's binfmt entry nothing arm64 runs here: not the tests, and not the
# generators the build itself runs. `make image-deps` (firmware/binfmt.sh) registers it.
flags=$(sed -n 's/^flags: //p' /proc/sys/fs/binfmt_misc/qemu-aarch64 2>/dev/null || true)
[[ $flags == *F* ]] ||
  fail "qemu-aarch64 is not registered with the F flag of binfmt_misc (make image-deps does it)"
backports=${OSTD_BACKPORTS:?the bookworm-backports packages (BACKPORTS of the Makefile)}

# --- What the chroot holds. Native (amd64): the cross toolchain, Debian's packaging
# tools, lintian (check-deb.sh), CMake, and what the tests run on the build machine
# (python3's DICOM and NIfTI writers for the fixtures, OpenCV's sample images).
NATIVE="build-essential crossbuild-essential-arm64 dpkg-dev debhelper fakeroot lintian cmake ninja-build pkgconf \
  python3 python3-pydicom python3-numpy python3-nibabel opencv-doc"
# arm64: debian/control's Build-Depends (the package), then what the tests add: GoogleTest
# and Google Benchmark, AprilTag (ostd bench, which the tests use), NIfTI, and Mesa's
# software renderer (the offscreen display the overlay tests draw with). libnifti2-dev is
# named because libniftiio-dev's nifti1_io.h includes its nifti1.h without depending on it
# (a development machine has it through other packages; this chroot has only what it names).
HOST="libeigen3-dev libopencv-dev libopencv-contrib-dev libtomlplusplus-dev nlohmann-json3-dev \
  libcli11-dev libassimp-dev libjpeg-dev libegl-dev libgles-dev libdrm-dev libgbm-dev \
  libgdcm-dev libniftiio-dev libnifti2-dev libznz-dev zlib1g-dev libsystemd-dev libarchive-dev \
  libsqlite3-dev libcairo2-dev \
  libgpiod-dev libcamera-dev \
  libgtest-dev libgmock-dev libbenchmark-dev libapriltag-dev libegl-mesa0 libgl1-mesa-dri"
includes=$(for p in $NATIVE; do echo "$p"; done; for p in $HOST; do echo "$p:arm64"; done)
key=$(echo "bookworm amd64+arm64 $NATIVE | $HOST | $backports" | sha256sum | cut -c1-16)
cache=${OSTD_CROSS_CACHE:-/var/cache/ostd-cross}
root=$cache/chroot-$key
mkdir -p "$cache/apt"
# One maker of the chroot at a time (two make targets, two sessions on one machine); the
# lock is let go once the chroot is there, so that a package and a test build can run
# in it side by side.
exec 9>"$cache/.lock"
flock 9

if [ ! -f "$root/.ostd-cross-complete" ]; then
  rm -rf --one-file-system "$root"
  echo "cross-arm64: making the cross-build chroot $root (mmdebstrap; once per package list)"
  start=$(date +%s)
  # The pin, copied in before mmdebstrap's apt first reads its preferences. A name
  # without an architecture pins only the native (amd64) package, so each is named
  # with :arm64 too.
  pindir=$(mktemp -d); trap 'rm -rf "$pindir"' EXIT
  printf '%s\n' '# ostd cross build: only these packages come from bookworm-backports.' \
    "Package: $backports $(for p in $backports; do printf '%s:arm64 ' "$p"; done)" \
    'Pin: release n=bookworm-backports' 'Pin-Priority: 500' >"$pindir/ostd-bookworm-backports"
  mmdebstrap --mode=root --variant=apt --architectures=amd64,arm64 --components=main \
    --include="$(echo $includes | tr ' ' ',')" \
    --skip=essential/unlink \
    --setup-hook='mkdir -p "$1"/var/cache/apt/archives/ "$1"/etc/apt/preferences.d' \
    --setup-hook="copy-in $pindir/ostd-bookworm-backports /etc/apt/preferences.d/" \
    --setup-hook="sync-in $cache/apt /var/cache/apt/archives/" \
    --customize-hook="sync-out /var/cache/apt/archives $cache/apt" \
    --customize-hook='rm -f "$1"/var/cache/apt/archives/*.deb' \
    bookworm "$root.new" \
    "deb http://deb.debian.org/debian bookworm main" \
    "deb http://deb.debian.org/debian bookworm-updates main" \
    "deb http://deb.debian.org/debian-security bookworm-security main" \
    "deb http://deb.debian.org/debian bookworm-backports main" >"$cache/mmdebstrap-$key.log" 2>&1 ||
    { tail -40 "$cache/mmdebstrap-$key.log" >&2; rm -rf --one-file-system "$root.new";
      fail "mmdebstrap failed (above: the end of $cache/mmdebstrap-$key.log)"; }
  mv "$root.new" "$root"
  # The pin must have reached the arm64 packages too, else libcamera-dev:arm64 0.0.3 and
  # libgpiod-dev:arm64 1.6 would have been taken and the build would fail far later.
  for p in libcamera-dev libgpiod-dev; do
    chroot "$root" dpkg-query -W -f '${Version}' "$p:arm64" | grep -q bpo12 ||
      fail "$p:arm64 is not from bookworm-backports in the chroot"
  done
  touch "$root/.ostd-cross-complete"
  echo "cross-arm64: chroot made in $(( $(date +%s) - start )) s"
  # Older chroots of other package lists are not needed any more.
  for old in "$cache"/chroot-*; do
    [ "$old" = "$root" ] || [ ! -d "$old" ] || rm -rf --one-file-system "$old"
  done
fi

# Runs COMMAND in the chroot with /proc, /dev and /tmp, DIR bound at /work and the source
# tree read-only at /src, all in a mount namespace of this command only (nothing to clean
# up, nothing left mounted if it is killed).
in_chroot() {
  local dir=$1; shift
  mkdir -p "$root/work" "$root/src"
  unshare --mount --propagation private -- /bin/sh -ec '
    root=$1; dir=$2; src=$3; shift 3
    mount -t proc proc "$root/proc"
    mount --rbind /dev "$root/dev"
    mount -t tmpfs tmpfs "$root/tmp"
    mount --bind "$dir" "$root/work"
    mount --bind -o ro "$src" "$root/src"
    exec chroot "$root" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root \
      LANG=C.UTF-8 "$@"' sh "$root" "$dir" "$src" "$@"
}

exec 9>&-
[ "$what" = chroot ] && exit 0
jobs=${JOBS:-$(nproc)}
mkdir -p "$out"; out=$(realpath "$out")
if [ "$what" = deb ]; then
  # From a copy of the tree, as `make deb` builds: dpkg-buildpackage writes into it.
  rm -rf "$out/ostd" "$out"/ostd_*; mkdir -p "$out/ostd"
  (cd "$src" && git ls-files -z --cached --others --exclude-standard | xargs -0 cp --parents -t "$out/ostd")
  echo "cross-arm64: dpkg-buildpackage -a arm64 (log: $out/build.log)"
  in_chroot "$out" /bin/sh -c "cd /work/ostd && DEB_BUILD_OPTIONS=parallel=$jobs \
    dpkg-buildpackage -a arm64 -b -us -uc" >"$out/build.log" 2>&1 ||
    { tail -40 "$out/build.log"; fail "dpkg-buildpackage -a arm64 failed"; }
  deb=$(cd "$out" && ls ostd_*_arm64.deb)
  [ "$(dpkg-deb -f "$out/$deb" Architecture)" = arm64 ] || fail "$deb is not an arm64 package"
  # The same checks as `make deb`'s, in the chroot: lintian, and the shipped arm64 ostd
  # run under qemu-user on its own factory config.
  in_chroot "$out" /src/tests/package/check-deb.sh "/work/$deb"
  echo "cross-arm64: $out/$deb"
else
  # The tests: CMake with Debian's cross compiler; libraries and CMake packages come from
  # the chroot's arm64 multiarch folders (/usr/lib/aarch64-linux-gnu), found by the
  # library architecture CMake takes from the compiler.
  cat >"$out/toolchain.cmake" <<'EOF'
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(PKG_CONFIG_EXECUTABLE /usr/bin/aarch64-linux-gnu-pkg-config)
EOF
  # OSTD_ARM64_TARGETS: the test programs to build (CMake targets), or "all". A test
  # program not built shows in ctest as TARGET_NOT_BUILT, which the Makefile's
  # OSTD_CTEST_ARGS leave out.
  targets=${OSTD_ARM64_TARGETS:-all}
  echo "cross-arm64: building $targets for arm64 in $out (log: $out/build.log)"
  # GoogleTest's test discovery runs each test program for its list of tests, with a
  # 5 s limit; under qemu-user on a loaded machine loading OpenCV alone can take longer
  # (test_mesh_loader timed out at build time here). PRE_TEST moves the discovery from the
  # build to ctest, where it runs once per program before its tests.
  in_chroot "$out" /bin/sh -c "cmake -S /src -B /work -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_TOOLCHAIN_FILE=/work/toolchain.cmake -DCMAKE_GTEST_DISCOVER_TESTS_DISCOVERY_MODE=PRE_TEST \
      && cmake --build /work -j$jobs --target $targets" \
    >"$out/build.log" 2>&1 || { tail -40 "$out/build.log"; fail "the arm64 build failed"; }
  for prog in "$out"/bin/test_*; do
    readelf -h "$prog" | grep -q 'Machine: *AArch64' || fail "$prog is not an arm64 program"
  done
  echo "cross-arm64: running the tests under qemu-user (ctest; log: $out/ctest.log)"
  # ctest's own arguments (OSTD_CTEST_ARGS) choose the tests; see the Makefile.
  # shellcheck disable=SC2086
  in_chroot "$out" /bin/sh -c "cd /work && ctest --output-on-failure ${OSTD_CTEST_ARGS:-}" 2>&1 |
    tee "$out/ctest.log"
  exit "${PIPESTATUS[0]}"
fi
