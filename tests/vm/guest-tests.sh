#!/bin/sh
# Runs inside the guest (see guest-init.sh): loads the virtual devices the tests use, from
# the kernel prepared by prepare-kernel.sh, and runs the device tests built on the host.
#
#   guest-tests.sh BUILD_DIR KERNEL_ROOT [GTEST_FILTER]
set -u
build=$1
kroot=$2
filter=${3:-*}
out=${OSTD_VM_OUT:-/tmp}
kmod() { modprobe -d "$kroot" "$@"; }
step() { echo "ostd-vm: $*"; }
die() { echo "ostd-vm: FAILED: $*"; exit 1; }

step "loading vivid (instance 0 single-planar, 1 multi-planar; video capture and output each)"
kmod vivid n_devs=2 multiplanar=1,2 node_types=0x101,0x101 || die "modprobe vivid"

step "loading vimc (built by prepare-kernel.sh): a media-controller camera for libcamera"
kmod vimc || die "modprobe vimc"
# test_vm_libcamera reloads it.
export OSTD_VM_KERNEL_ROOT="$kroot"

step "making a gpio-sim chip with the board's button and buzzer lines (board/qemu/ostd.toml)"
kmod configfs || die "modprobe configfs"
grep -q configfs /proc/mounts || mount -t configfs configfs /sys/kernel/config || die "configfs"
kmod gpio-sim || die "modprobe gpio-sim (built by prepare-kernel.sh)"
sim=/sys/kernel/config/gpio-sim/ostd-buttons
mkdir -p "$sim/bank0" || die "gpio-sim configfs"
echo 8 >"$sim/bank0/num_lines"
echo ostd-buttons >"$sim/bank0/label" 2>/dev/null
n=0
# BUZZER (offset 3) is the nerve alarm's output (alarm.line in board/qemu/ostd.toml).
for name in BRIGHTNESS_UP BRIGHTNESS_DOWN RECALIBRATE BUZZER; do
  mkdir -p "$sim/bank0/line$n"
  echo "$name" >"$sim/bank0/line$n/name"
  n=$((n + 1))
done
echo 1 >"$sim/live" || die "gpio-sim live"
step "binding a backlight (arcxcnn_bl at 0x5a) and a PWM controller (pca9685 at 0x40), built by prepare-kernel.sh, on i2c-stub"
kmod i2c-stub chip_addr=0x5a,0x40 || die "modprobe i2c-stub"
kmod i2c-dev || die "modprobe i2c-dev"
kmod arcxcnn_bl || die "modprobe arcxcnn_bl"
kmod pwm-pca9685 || die "modprobe pwm-pca9685"
for bus in /sys/bus/i2c/devices/i2c-*; do
  if [ "$(cat "$bus/name")" = "SMBus stub driver" ]; then
    echo "arc2c0608 0x5a" >"$bus/new_device" || die "instantiating the backlight on $bus"
    echo "pca9685 0x40" >"$bus/new_device" || die "instantiating the PWM controller on $bus"
  fi
done
step "loading virtio-gpu (the display: KMS connector Virtual-1)"
kmod virtio-gpu || die "modprobe virtio-gpu"
ls -l /dev/dri/ /dev/video* /dev/gpiochip* /sys/class/backlight/ /sys/class/pwm/ 2>&1

step "running the device tests"
"$build/bin/test_vm_devices" --gtest_output="xml:$out/test_vm_devices.xml" --gtest_color=no \
  --gtest_filter="$filter"
rc=$?
step "device tests exit $rc"
exit $rc
