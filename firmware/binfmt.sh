#!/bin/bash
# make image-deps: lets this machine run arm64 programs through qemu-user, which the rpi4
# image needs (mmdebstrap runs the arm64 packages' scripts). binfmt_misc is mounted where
# systemd does not (a container, a build machine without systemd as PID 1), and
# qemu-user-static's formats registered where binfmt-support did not. A machine where
# neither works can still build the qemu-amd64 image: this only warns.
set -u
if [ ! -e /proc/sys/fs/binfmt_misc/register ]; then
  mount -t binfmt_misc binfmt_misc /proc/sys/fs/binfmt_misc 2>/dev/null ||
    { echo "make image-deps: cannot mount binfmt_misc: the rpi4 image cannot be built here"; exit 0; }
fi
[ -e /proc/sys/fs/binfmt_misc/qemu-aarch64 ] || update-binfmts --enable qemu-aarch64 >/dev/null 2>&1 || true
if arch-test arm64 >/dev/null 2>&1; then :; else
  echo "make image-deps: arm64 programs do not run here (arch-test arm64): the rpi4 image cannot be built here"
fi
exit 0
