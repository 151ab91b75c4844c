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

# raspi-firmware's settings as Debian's Raspberry Pi images set them (image-specs): the
# root by its label, the serial console on the GPIO header's UART, and then its hook run
# again so that cmdline.txt says so. The root is mounted read-only from the start ("ro";
# fstab says so too, for after a kernel upgrade rewrote cmdline.txt).
board_customize() {
  local root=$1 kver
  local conf=$root/etc/default/raspi-firmware
  [ -f "$conf" ] || { echo "build-image: raspi-firmware left no $conf" >&2; return 1; }
  if grep -q '^#\?ROOTPART=' "$conf"; then sed -i 's|^#\?ROOTPART=.*|ROOTPART=LABEL=RASPIROOT|' "$conf"
  else echo 'ROOTPART=LABEL=RASPIROOT' >>"$conf"; fi
  if grep -q '^#\?CONSOLES=' "$conf"; then sed -i 's|^#\?CONSOLES=.*|CONSOLES="ttyS1,115200"|' "$conf"
  else echo 'CONSOLES="ttyS1,115200"' >>"$conf"; fi
  kver=$(ls "$root/lib/modules" | sort -V | tail -1)
  chroot "$root" /etc/kernel/postinst.d/z50-raspi-firmware "$kver"
  sed -i -e 's/ rw / ro /' -e 's/ rw$/ ro/' "$root/boot/firmware/cmdline.txt"
  # Debian's images drop cma=64M on the Pi 4, whose firmware sets the CMA area itself.
  sed -i 's/cma=64M //' "$root/boot/firmware/cmdline.txt"
}
