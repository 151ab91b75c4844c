#!/bin/bash
# Boots a qemu-amd64 image as one box under QEMU without KVM (TCG), its disk a qcow2
# overlay on the image so that the image itself is never written:
#
#   firmware/qemu-box.sh IMAGE DIR NAME PORT
#
# DIR/NAME.qcow2 (made when missing, kept across boots: a second boot is the same box),
# DIR/NAME.vars (its UEFI variables), DIR/NAME.console (the serial console), DIR/NAME.pid.
# The box's SSH is forwarded to 127.0.0.1:PORT, nowhere else. QEMU runs in the foreground;
# killing it is cutting the box's power.
set -euo pipefail
[ $# -eq 4 ] || { echo "usage: $0 IMAGE DIR NAME PORT" >&2; exit 2; }
image=$(realpath "$1"); dir=$2; name=$3; port=$4
ovmf_code=/usr/share/OVMF/OVMF_CODE_4M.fd
[ -f "$ovmf_code" ] || { echo "qemu-box: $ovmf_code missing (make image-deps installs ovmf)" >&2; exit 1; }
mkdir -p "$dir"
[ -f "$dir/$name.qcow2" ] || qemu-img create -q -f qcow2 -b "$image" -F raw "$dir/$name.qcow2"
[ -f "$dir/$name.vars" ] || cp /usr/share/OVMF/OVMF_VARS_4M.fd "$dir/$name.vars"
exec qemu-system-x86_64 -machine q35,accel=tcg -cpu max -smp 2 -m 1536 \
  -drive if=pflash,format=raw,readonly=on,file="$ovmf_code" \
  -drive if=pflash,format=raw,file="$dir/$name.vars" \
  -drive file="$dir/$name.qcow2",format=qcow2,if=virtio \
  -netdev user,id=net0,hostfwd=tcp:127.0.0.1:"$port"-:22 -device virtio-net-pci,netdev=net0 \
  -vga none -device virtio-gpu-pci -display none -monitor none \
  -serial file:"$dir/$name.console" -pidfile "$dir/$name.pid"
