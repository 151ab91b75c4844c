#!/usr/bin/env bash
# Boots the guest (tests/vm/prepare-kernel.sh's kernel, an initramfs made here) under
# QEMU and runs one shell command in it, in the host's root file system seen read-only
# with a RAM overlay (see guest-init.sh). The guest's console goes to OUT/guest.log and
# is printed; the exit status is the command's.
#
#   run-guest.sh KERNEL_DIR OUT_DIR 'command'
#
#   OSTD_VM_TIMEOUT_S  the whole boot and run (default 1800: TCG is slow)
#   OSTD_VM_MEM_MB     guest memory (default 2048)
set -euo pipefail

kdir=$1
out=$(mkdir -p "$2" && cd "$2" && pwd)
cmd=$3
here=$(cd "$(dirname "$0")" && pwd)
kver=$(basename "$kdir")
mods="$kdir/root/lib/modules/$kver"

# The initramfs: busybox, this init and the modules that mount the root. It is rebuilt
# every run (under a second), so a change of guest-init.sh is always in it.
ird=$(mktemp -d)
trap 'rm -rf "$ird"' EXIT
mkdir -p "$ird/bin" "$ird/modules" "$ird/proc" "$ird/sys" "$ird/dev"
cp /bin/busybox "$ird/bin/busybox"
ln -s busybox "$ird/bin/sh"
cp "$here/guest-init.sh" "$ird/init"
chmod +x "$ird/init"
for m in fs/netfs/netfs net/9p/9pnet net/9p/9pnet_virtio fs/9p/9p fs/overlayfs/overlay; do
  xz -dc "$mods/kernel/$m.ko.xz" >"$ird/modules/$(basename "$m").ko"
done
(cd "$ird" && find . | cpio -o -H newc --quiet | gzip -1) >"$out/initramfs.cpio.gz"

# A command line cannot hold spaces inside a value: hand the command over as a file.
printf '%s\n' "$cmd" >"$out/command.sh"

# Under TCG the 6.12 kernel now and then dies of an int3 while it patches its own code
# across the two CPUs, seconds into the boot and before our init runs (seen once in
# dozens of boots). That says nothing of ostd: such a boot is tried again, twice at most;
# a panic after init started is a failure as any other.
for attempt in 1 2 3; do
  rm -f "$out/guest.log"

  # TCG, as on the CI machines (no KVM); OSTD_VM_ACCEL=kvm where nested KVM works.
  accel=${OSTD_VM_ACCEL:-tcg}
  # The QEMU monitor on a loopback port, for screendumps the guest asks for: it writes
  # OUT/NAME.screendump and waits for OUT/NAME.ppm, the picture on the virtual screen.
  port=$((20000 + RANDOM % 20000))
  status=0
  timeout "${OSTD_VM_TIMEOUT_S:-1800}" qemu-system-x86_64 \
    -machine q35,accel=$accel -cpu max -smp 2 -m "${OSTD_VM_MEM_MB:-2048}" \
    -kernel "$kdir/root/boot/vmlinuz-$kver" -initrd "$out/initramfs.cpio.gz" \
    -append "console=ttyS0 panic=-1 loglevel=4 ostd.run=$out/command.sh ostd.out=$out" \
    -virtfs local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap \
    -virtfs local,path="$out",mount_tag=out,security_model=none \
    -vga none -device virtio-gpu-pci \
    -display none -monitor tcp:127.0.0.1:$port,server,nowait -serial file:"$out/guest.log" \
    -nic none -no-reboot &
  qemu=$!
  while kill -0 "$qemu" 2>/dev/null; do
    for request in "$out"/*.screendump; do
      [ -e "$request" ] || continue
      name=$(basename "$request" .screendump)
      if exec 3<>"/dev/tcp/127.0.0.1/$port"; then
        printf 'screendump %s\n' "$out/.$name.ppm" >&3
        # Written when its size stops growing (the prompt QEMU answers with ends no line).
        last=-1
        for _ in $(seq 100); do
          sleep 0.3
          size=$(stat -c %s "$out/.$name.ppm" 2>/dev/null || echo -1)
          [ "$size" -gt 0 ] && [ "$size" -eq "$last" ] && break
          last=$size
        done
        exec 3>&-
        mv "$out/.$name.ppm" "$out/$name.ppm" 2>/dev/null || true
      fi
      rm -f "$request"
    done
    sleep 0.2
  done
  wait "$qemu" || status=$?
  if [ -f "$out/guest.log" ] && grep -q "Kernel panic" "$out/guest.log" &&
    ! grep -q "^ostd-vm:" "$out/guest.log" && [ "$attempt" -lt 3 ]; then
    echo "vm-test: the guest's kernel panicked while booting (attempt $attempt), booting again" >&2
    cp "$out/guest.log" "$out/guest-panic-$attempt.log"
    status=0
    continue
  fi
  break
done
if [ "$status" -eq 124 ]; then
  echo "vm-test: the guest did not finish within ${OSTD_VM_TIMEOUT_S:-1800} s" >&2
fi
[ -f "$out/guest.log" ] || { echo "vm-test: no guest log" >&2; exit 1; }
tr -d '\r' <"$out/guest.log" >"$out/guest.log.txt" && mv "$out/guest.log.txt" "$out/guest.log"
rc=$(sed -n 's/^ostd-vm: exit \([0-9]*\)$/\1/p' "$out/guest.log" | tail -n 1)
[ -n "$rc" ] || rc=1
exit "$rc"
