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
# The initramfs is made once, by board_customize, after every package is installed. Left
# to the packages it is made at least twice under qemu-user: by the kernel's postinst
# (update-initramfs -c, while later packages' hooks may not be there yet) and again by
# initramfs-tools' trigger (update-initramfs -u) once raspi-firmware, udev and the rest
# are configured. Each time mkinitramfs runs several programs for each of the ~2000
# modules that MODULES=most takes (realpath, readlink, mkdir, cp, modinfo), every one an
# emulated process start (firmware/README.md has the figures).
# INITRD=No is the kernel hook's own switch (/etc/kernel/postinst.d/initramfs-tools); with
# no initramfs made, the trigger's -u finds no version to update and does nothing.
export INITRD=No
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
  # The one initramfs (see INITRD above), with the box's module selection
  # (rootfs/rpi4/etc/initramfs-tools: MODULES=most's storage and USB classes, without its
  # network-root and other classes a Pi does not boot from). Its post-update hook copies
  # it to /boot/firmware; raspi-firmware's kernel hook then writes config.txt and
  # cmdline.txt with the settings above.
  [ ! -e "$root/boot/initrd.img-$kver" ] || { echo "build-image: an initramfs was made during the installation (INITRD=No ignored?)" >&2; return 1; }
  chroot "$root" env -u INITRD update-initramfs -c -k "$kver"
  chroot "$root" /etc/kernel/postinst.d/z50-raspi-firmware "$kver"
  sed -i -e 's/ rw / ro /' -e 's/ rw$/ ro/' "$root/boot/firmware/cmdline.txt"
  # Debian's images drop cma=64M on the Pi 4, whose firmware sets the CMA area itself.
  sed -i 's/cma=64M //' "$root/boot/firmware/cmdline.txt"
}
