# The test board: a PC under QEMU (no KVM needed), booted by OVMF's UEFI and systemd-boot,
# with virtio disk, network and GPU. Sourced by build-image.sh.
ARCH=amd64
# The box's config: board/qemu-amd64/ostd.toml becomes /etc/ostd/ostd.toml.
BOARD_CONFIG=board/qemu-amd64/ostd.toml
# Debian's kernel (6.1: virtio-gpu, virtio-blk, virtio-net) and systemd-boot's EFI binary.
PACKAGES="linux-image-amd64 systemd-boot-efi"
# Partition 1: the EFI system partition, read only by the firmware (not mounted).
BOOT_LABEL=OSTDBOOT
ROOT_LABEL=OSTDROOT
BOOT_PART_TYPE=ef
BOOT_START_MIB=1
BOOT_SIZE_MIB=128
BOOT_MOUNT=
CONSOLE=ttyS0,115200

# The EFI system partition: systemd-boot as the removable-media loader (no NVRAM entry
# needed), the kernel and initrd beside it, one entry that boots the root read-only.
# no_timer_check: under QEMU's emulation on a loaded machine the kernel's early check that
# the IO-APIC timer ticks can miss its window and panic ("IO-APIC + timer doesn't work!",
# seen in make image-test at a load of 17 on two cores); the emulated timer does work.
board_boot_files() {
  local root=$1 boot=$2 kernel initrd
  kernel=$(ls "$root"/boot/vmlinuz-* | sort -V | tail -1)
  initrd=$root/boot/initrd.img-${kernel##*/vmlinuz-}
  mkdir -p "$boot/EFI/BOOT" "$boot/loader/entries"
  cp "$root/usr/lib/systemd/boot/efi/systemd-bootx64.efi" "$boot/EFI/BOOT/BOOTX64.EFI"
  cp "$kernel" "$boot/vmlinuz"
  cp "$initrd" "$boot/initrd.img"
  printf 'default ostd.conf\ntimeout 0\n' >"$boot/loader/loader.conf"
  printf '%s\n' "title ostd (${kernel##*/vmlinuz-})" 'linux /vmlinuz' 'initrd /initrd.img' \
    "options root=LABEL=$ROOT_LABEL ro rootwait console=$CONSOLE no_timer_check" \
    >"$boot/loader/entries/ostd.conf"
}
