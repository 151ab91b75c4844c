#!/bin/bash
# Checks the rpi4 image's layout without a Pi and without mounting anything: the
# partition table the Pi's boot ROM reads, the firmware partition as Debian's Raspberry Pi
# images have it (raspi-firmware's files, the Pi 4's device tree, the kernel and initrd,
# config.txt and cmdline.txt booting the root by its label), and the root and state file
# systems (read with debugfs). Prints "N passed, M failed"; exits 1 on a failure.
#
#   firmware/check-rpi4-image.sh IMAGE
#
# OSTD_KEEP_CHECK=1 keeps the extracted partitions and listings for a look at a failure.
set -euo pipefail
[ $# -eq 1 ] || { echo "usage: $0 IMAGE" >&2; exit 2; }
image=$1; src=$(cd "$(dirname "$0")/.." && pwd)
t=$(mktemp -d /tmp/ostd-rpi4-check.XXXXXX)
if [ -n "${OSTD_KEEP_CHECK:-}" ]; then echo "check-rpi4-image: keeping $t"; else trap 'rm -rf "$t"' EXIT; fi
# shellcheck source=firmware/checks.sh
source "$(dirname "$0")/checks.sh"

sfdisk --json "$image" >"$t/table.json"
part() {  # part N FIELD: a field of partition N of the table
  python3 -c "import json,sys; p=json.load(open('$t/table.json'))['partitiontable']; print(p['partitions'][$1-1].get('$2','') if '$2' != 'label' else p['label'])"
}
check "an MBR partition table (the Pi's boot ROM reads no GPT)" test "$(part 1 label)" = dos
check "three partitions" test "$(python3 -c "import json; print(len(json.load(open('$t/table.json'))['partitiontable']['partitions']))")" = 3
check "partition 1 is FAT32 (LBA) from 4 MiB, as Debian's images" \
  test "$(part 1 type) $(part 1 start)" = "c 8192"
check "partitions 2 and 3 are Linux" test "$(part 2 type) $(part 3 type)" = "83 83"

extract() {  # extract N FILE
  dd if="$image" of="$2" bs=512 skip="$(part "$1" start)" count="$(part "$1" size)" status=none
}
extract 1 "$t/boot.fat"; extract 2 "$t/root.ext4"; extract 3 "$t/state.ext4"
export MTOOLS_SKIP_CHECK=1
check "the firmware partition is labelled RASPIFIRM" bash -c "mlabel -i '$t/boot.fat' -s :: | grep -q RASPIFIRM"
mdir -i "$t/boot.fat" -b :: >"$t/boot.list"
for f in start4.elf fixup4.dat bcm2711-rpi-4-b.dtb config.txt cmdline.txt; do
  check "the firmware partition holds $f" has "$t/boot.list" "::/$f\$"
done
check "and the kernel and the initrd" bash -c "grep -q '::/vmlinuz-' '$t/boot.list' && grep -q '::/initrd.img-' '$t/boot.list'"
# The initramfs finds the root: the SD card's controller driver, ext4 and USB storage (all
# modules in Debian's arm64 kernel; mmc_block and the PCIe bridge are built in) are
# in it (a cpio, compressed with zstd, or with gzip where the image has no zstd, as
# initramfs-tools falls back to).
mcopy -n -i "$t/boot.fat" "::$(sed -n 's|^::/\(initrd.img-[^ ]*\)$|\1|p' "$t/boot.list" | head -1)" "$t/initrd.img"
{ zstd -q -dc "$t/initrd.img" 2>/dev/null || gzip -dc "$t/initrd.img"; } | cpio -it --quiet >"$t/initrd.list" 2>/dev/null || true
check "the initramfs can be listed" test -s "$t/initrd.list"
for m in sdhci-iproc ext4 usb-storage; do
  check "the initramfs holds $m" grep -q "/$m\.ko" "$t/initrd.list"
done
# MODULES=most's net class would add every Ethernet driver, the Pi's own (bcmgenet) and
# the USB and PCI ones among them. The few under drivers/net that are there (cnic, cxgb3,
# cxgb4, qed) come as dependencies of the scsi class's iSCSI offload drivers.
check "and no network-root drivers (MODULES=most's net class left out)" \
  bash -c "! grep -Eq '/(bcmgenet|r8169|e1000e|igb|smsc95xx|lan78xx|ax88179_178a)\.ko' '$t/initrd.list'"
mtype -i "$t/boot.fat" ::config.txt >"$t/config.txt"
mtype -i "$t/boot.fat" ::cmdline.txt >"$t/cmdline.txt"
check "config.txt boots the arm64 kernel" has "$t/config.txt" "^arm_64bit=1"
check "config.txt names the kernel and the initrd on the partition" \
  bash -c "grep -q '^kernel=vmlinuz-' '$t/config.txt' && grep -q '^initramfs initrd.img-' '$t/config.txt'"
check "cmdline.txt finds the root by its label" has "$t/cmdline.txt" "root=LABEL=RASPIROOT"
check "cmdline.txt has the serial console on ttyS1" has "$t/cmdline.txt" "console=ttyS1,115200"

e2() { debugfs -R "$2" "$t/$1.ext4" 2>/dev/null; }
check "the root file system is ext4 labelled RASPIROOT" \
  test "$(dumpe2fs -h "$t/root.ext4" 2>/dev/null | sed -n 's/^Filesystem volume name: *//p')" = RASPIROOT
check "the state file system is ext4 labelled OSTDSTATE" \
  test "$(dumpe2fs -h "$t/state.ext4" 2>/dev/null | sed -n 's/^Filesystem volume name: *//p')" = OSTDSTATE
e2 root "cat /etc/fstab" >"$t/fstab"
check "fstab mounts the root read-only" grep -Eq '^LABEL=RASPIROOT / ext4 ro' "$t/fstab"
check "fstab mounts the firmware partition read-only at /boot/firmware" \
  grep -Eq '^LABEL=RASPIFIRM /boot/firmware vfat ro' "$t/fstab"
check "fstab mounts the state partition at /var/lib/ostd" grep -Eq '^LABEL=OSTDSTATE /var/lib/ostd ext4 rw' "$t/fstab"
e2 root "dump /usr/bin/bash $t/bash"
check "the programs are arm64 (ELF machine 183)" \
  test "$(od -An -j18 -N2 -tu2 "$t/bash" | tr -d ' ')" = 183
e2 root "cat /etc/ostd/ostd.toml" >"$t/ostd.toml"
check "/etc/ostd/ostd.toml is board/rpi4/ostd.toml" cmp -s "$t/ostd.toml" "$src/board/rpi4/ostd.toml"
e2 root "cat /etc/default/raspi-firmware" >"$t/raspi-firmware"
check "raspi-firmware's config keeps the root by label on kernel upgrades" \
  has "$t/raspi-firmware" "^ROOTPART=LABEL=RASPIROOT"
e2 root "ls /etc/ssh" >"$t/ssh.list"
check "the image has no SSH host keys (the first boot makes them)" bash -c "! grep -q ssh_host_ '$t/ssh.list'"
# Empty, as mmdebstrap leaves it and machine-id(5) advises for an image: systemd makes one
# at boot and mounts it over the read-only file; ostd-firstboot commits it.
e2 root "stat /etc/machine-id" >"$t/machine-id.stat"
check "the machine id is left for the first boot (an empty /etc/machine-id)" \
  bash -c "grep -q 'Type: regular' '$t/machine-id.stat' && grep -Eq 'Size: 0\$' '$t/machine-id.stat'"
check "admin has an authorized key" bash -c "debugfs -R 'cat /home/admin/.ssh/authorized_keys' '$t/root.ext4' 2>/dev/null | grep -q '^ssh-'"
check "sshd takes keys only" bash -c "debugfs -R 'cat /etc/ssh/sshd_config.d/ostd.conf' '$t/root.ext4' 2>/dev/null | grep -q '^PasswordAuthentication no'"
if e2 root "stat /usr/bin/ostd" | grep -q "Type: regular"; then
  check "the ostd package is installed" true
  e2 root "stat /etc/systemd/system/multi-user.target.wants/ostd.service" >"$t/wants.txt"
  check "ostd.service is enabled" has "$t/wants.txt" "Type: symlink"
  e2 root "cat /usr/lib/tmpfiles.d/ostd.conf" >"$t/tmpfiles.conf"
  check "its tmpfiles make the calibration store the group ostd's, setgid" \
    grep -Eq '^d /var/lib/ostd/calibration +2770 ostd ostd' "$t/tmpfiles.conf"
  # The arm64 ostd run under qemu-user on the image's own /usr: every library it links
  # is in the image, at the version it was built against (the dynamic loader says
  # which one is missing otherwise).
  mkdir -p "$t/root"
  debugfs -R "rdump /usr $t/root" "$t/root.ext4" 2>/dev/null
  debugfs -R "rdump /etc $t/root" "$t/root.ext4" 2>/dev/null
  ln -s usr/lib "$t/root/lib"
  # qemu-user finds a library under the prefix, but the host's kernel follows the
  # symbolic links: the absolute ones (liblapack.so.3 -> /etc/alternatives/...) are made
  # to point into the copy, as they would resolve on the box.
  find "$t/root" -type l -lname '/*' -print0 | while IFS= read -r -d '' l; do
    ln -sfn "$t/root$(readlink "$l")" "$l"
  done
  check "the arm64 ostd runs on the image's libraries (qemu-user)" \
    bash -c "qemu-aarch64-static -L '$t/root' '$t/root/usr/bin/ostd' --version >'$t/version.txt' 2>&1"
  check "and is this tree's version" has "$t/version.txt" "$(dpkg-parsechangelog -l "$src/debian/changelog" -S Version | sed 's/-[^-]*$//')"
else
  echo "NOTE: the image holds no ostd package (built with OSTD_DEB_ARM64=none)"
fi
echo "$passes passed, $fails failed"
[ "$fails" -eq 0 ]
