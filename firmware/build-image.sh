#!/bin/bash
# The image recipe: a bootable Debian 12 disk image for one board, made by mmdebstrap from
# Debian's archive, with the ostd package, the board's files, key-only SSH and a read-mostly
# root (firmware/README.md).
#
#   firmware/build-image.sh BOARD OSTD_DEB AUTHORIZED_KEYS OUT.img
#
# OSTD_DEB "none" builds the board's image without the ostd package (the rpi4 image until
# an arm64 package is built: its layout, firmware partition and system can be checked).
# BOARD is a file of firmware/boards/ (qemu-amd64, rpi4). The disk holds three partitions:
# 1 the boot partition (FAT: the EFI system partition, or the Pi's firmware partition),
# 2 the root file system (ext4, mounted read-only), 3 the state (ext4, /var/lib/ostd, the
# one place the box writes to and keeps). Downloads are cached in $OSTD_IMAGE_CACHE
# (default /var/cache/ostd-image), keyed by the recipe. Runs as root (mmdebstrap's root
# mode: the root file system needs files owned by other users).
set -euo pipefail

usage() { echo "usage: $0 BOARD OSTD_DEB AUTHORIZED_KEYS OUT.img" >&2; exit 2; }
[ $# -eq 4 ] || usage
board=$1; deb=$2; keys=$3; out=$4
here=$(cd "$(dirname "$0")" && pwd); src=$(cd "$here/.." && pwd)

fail() { echo "build-image: $*" >&2; exit 1; }
[ -f "$here/boards/$board.sh" ] ||
  fail "no board \"$board\": expected one of $(cd "$here/boards" && ls ./*.sh | sed 's|./||; s|\.sh$||' | tr '\n' ' ')"
if [ "$deb" != none ]; then
  [ -f "$deb" ] || fail "$deb: no such package (make deb builds it)"
  dpkg-deb -f "$deb" Package | grep -qx ostd || fail "$deb: not the ostd package"
  deb=$(realpath "$deb")
fi
[ -f "$keys" ] || fail "$keys: no such file: give the SSH public key(s) that may log in (AUTHORIZED_KEYS=~/.ssh/id_ed25519.pub)"
# Every line must be a public key: a private key or a typo here would leave a box nobody
# can log in to.
n=0
while IFS= read -r line; do
  case $line in ''|'#'*) continue ;; esac
  n=$((n + 1))
  ssh-keygen -l -f /dev/stdin <<<"$line" >/dev/null 2>&1 ||
    fail "$keys:$n: not an SSH public key (expected a line like \"ssh-ed25519 AAAA... user@host\")"
done <"$keys"
[ "$n" -gt 0 ] || fail "$keys: holds no key"
[ "$(id -u)" -eq 0 ] || fail "must run as root (mmdebstrap makes files of other owners; make image uses sudo)"

# shellcheck source=boards/qemu-amd64.sh
. "$here/boards/$board.sh"
if [ "$deb" != none ]; then
  deb_arch=$(dpkg-deb -f "$deb" Architecture)
  [ "$deb_arch" = "$ARCH" ] || fail "$deb is for $deb_arch, the board $board is $ARCH"
fi
work=$(mktemp -d "$(dirname "$(realpath -m "$out")")/.image-$board.XXXXXX")
# Never below a mount: mmdebstrap mounts /proc, /sys and /dev into the root while it runs.
cleanup() {
  if findmnt -rno TARGET | grep -q "^$work/"; then echo "build-image: $work still has mounts; left in place" >&2
  else rm -rf --one-file-system "$work"; fi
}
trap cleanup EXIT
root=$work/root

mirror=http://deb.debian.org/debian
security=http://deb.debian.org/debian-security
components="main non-free-firmware"
# Every board: systemd with udev and networkd, OpenSSH's server, sudo for the technician,
# python3 for Ansible's modules (firmware/ansible), the clock from the network (the Pi has
# no real-time clock, and calibrations and releases are named by the time).
COMMON_PACKAGES="systemd systemd-sysv udev dbus libpam-systemd openssh-server sudo python3 \
  systemd-timesyncd e2fsprogs kmod procps iproute2 less"
# The cache key: what decides which packages are downloaded (the ostd package's own
# dependencies add to the same cache; apt takes the versions it needs from it).
key=$(echo "bookworm $ARCH $components $COMMON_PACKAGES $PACKAGES" | sha256sum | cut -c1-16)
cache=${OSTD_IMAGE_CACHE:-/var/cache/ostd-image}/$board-$key
mkdir -p "$cache/apt"
start=$(date +%s)
ostd_hooks=()
if [ "$deb" != none ]; then
  ostd_hooks=(--customize-hook="upload $deb /tmp/ostd.deb"
    --customize-hook='chroot "$1" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends /tmp/ostd.deb'
    --customize-hook='rm -f "$1"/tmp/ostd.deb')
else
  echo "build-image: WITHOUT the ostd package (OSTD_DEB none): the board's system only"
fi
echo "build-image: $board ($ARCH): the root file system (mmdebstrap; cache $cache)"
# The ostd package goes in last, by apt from its file, so that apt resolves its Depends
# from the archive (libgpiod3 and libcamera0.3 from bookworm-backports, the only suite that
# has them).
mmdebstrap --mode=root --variant=apt --architectures="$ARCH" --components="$components" \
  --include="$(echo "$COMMON_PACKAGES $PACKAGES" | tr ' ' ',')" \
  --skip=essential/unlink \
  --setup-hook='mkdir -p "$1"/var/cache/apt/archives/' \
  --setup-hook="sync-in $cache/apt /var/cache/apt/archives/" \
  "${ostd_hooks[@]}" \
  --customize-hook="sync-out /var/cache/apt/archives $cache/apt" \
  --customize-hook="\"$here/customize.sh\" \"\$1\" \"$board\" \"$src\" \"$(realpath "$keys")\" $([ "$deb" = none ] && echo no-ostd || echo ostd)" \
  bookworm "$root" \
  "deb $mirror bookworm $components" \
  "deb $mirror bookworm-updates $components" \
  "deb $security bookworm-security $components" \
  "deb $mirror bookworm-backports $components" >"$work/mmdebstrap.log" 2>&1 ||
  { tail -40 "$work/mmdebstrap.log" >&2; fail "mmdebstrap failed (above: the end of its log)"; }
echo "build-image: root file system done in $(( $(date +%s) - start )) s"

# --- The partitions, each made from a folder without mounting anything (no loop device
# needed): FAT by mkfs.vfat + mtools, ext4 by mkfs.ext4 -d.
mkdir -p "$work/boot" "$work/state"
board_boot_files "$root" "$work/boot"
# The boot files live on partition 1; the root keeps only the empty mount point.
if [ -n "${BOOT_MOUNT:-}" ]; then find "$root$BOOT_MOUNT" -mindepth 1 -delete; fi

mib=$((1024 * 1024))
boot_start=$BOOT_START_MIB
boot_size=$BOOT_SIZE_MIB
root_used=$(du -s --block-size=1M "$root" | cut -f1)
root_size=$(( root_used + root_used / 4 + 128 ))  # room for a package upgrade's unpacking
state_size=${STATE_SIZE_MIB:-512}
root_start=$((boot_start + boot_size)); state_start=$((root_start + root_size))
total=$((state_start + state_size))

rm -f "$work/boot.fat"
mkfs.vfat -F 32 -n "$BOOT_LABEL" -C "$work/boot.fat" $((boot_size * 1024)) >/dev/null
if [ -n "$(ls -A "$work/boot")" ]; then mcopy -s -i "$work/boot.fat" "$work/boot"/* ::/; fi
mkfs.ext4 -q -F -L "$ROOT_LABEL" -E root_owner=0:0 -d "$root" "$work/root.ext4" "${root_size}M"
mkfs.ext4 -q -F -L OSTDSTATE -d "$work/state" "$work/state.ext4" "${state_size}M"

truncate -s "${total}M" "$work/disk.img"
# MBR, as the Pi's boot ROM needs; OVMF takes an EFI system partition (type ef) on it too.
sfdisk -q "$work/disk.img" <<EOF
label: dos
start=${boot_start}MiB, size=${boot_size}MiB, type=$BOOT_PART_TYPE, bootable
start=${root_start}MiB, size=${root_size}MiB, type=83
start=${state_start}MiB, size=${state_size}MiB, type=83
EOF
dd if="$work/boot.fat" of="$work/disk.img" bs=1M seek="$boot_start" conv=notrunc,sparse status=none
dd if="$work/root.ext4" of="$work/disk.img" bs=1M seek="$root_start" conv=notrunc,sparse status=none
dd if="$work/state.ext4" of="$work/disk.img" bs=1M seek="$state_start" conv=notrunc,sparse status=none
mv "$work/disk.img" "$out"
echo "build-image: $out: ${total} MiB (boot ${boot_size}, root ${root_size} with ${root_used} used, state ${state_size}) in $(( $(date +%s) - start )) s"
