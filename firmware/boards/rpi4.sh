# The Raspberry Pi 4 (arm64), as Debian's own Raspberry Pi images build it (salsa
# raspi-team image-specs): linux-image-arm64 and raspi-firmware, the FAT firmware partition
# labelled RASPIFIRM from 4 MiB, the root found by its label, the serial console on ttyS1.
# Sourced by build-image.sh. Building it on an amd64 machine runs the arm64 packages'
# scripts under qemu-user (binfmt_misc; make image-deps registers it).
ARCH=arm64
# The box's config: board/rpi4/ostd.toml becomes /etc/ostd/ostd.toml.
BOARD_CONFIG=board/rpi4/ostd.toml
# raspi-firmware: the Pi's boot firmware and the kernel hooks that copy the kernel, the
# initrd and the device trees to /boot/firmware and write config.txt and cmdline.txt.
# firmware-brcm80211 and bluez-firmware: the Pi 4's Wi-Fi and Bluetooth, as Debian's
# images have them.
PACKAGES="linux-image-arm64 raspi-firmware firmware-brcm80211 bluez-firmware"
BOOT_LABEL=RASPIFIRM
ROOT_LABEL=RASPIROOT
BOOT_PART_TYPE=c
BOOT_START_MIB=4
BOOT_SIZE_MIB=508
# Mounted read-only at /boot/firmware (raspi-firmware's hooks write there on a kernel
# upgrade: remount it read-write first).
BOOT_MOUNT=/boot/firmware
CONSOLE=ttyS1,115200

# The firmware partition is what raspi-firmware's hooks left in /boot/firmware: the boot
# firmware, the kernel, the initrd, the Pi's device trees, config.txt and cmdline.txt.
board_boot_files() {
  local root=$1 boot=$2
  [ -f "$root/boot/firmware/config.txt" ] || { echo "build-image: raspi-firmware wrote no config.txt" >&2; return 1; }
  cp -a "$root/boot/firmware/." "$boot/"
}
