#!/bin/sh
# /init of the guest's initramfs (busybox sh). It mounts the host's root file system
# read-only over virtio-9p with a RAM overlay on top, so the guest runs the host's own
# build, libraries and tools unchanged and may write anywhere without touching the host;
# then it runs the command given on the kernel command line in that root and powers off.
# Its output is the serial console, which the host keeps as the guest's log.
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev

arg() { sed -n "s/.*\\b$1=\\([^ ]*\\).*/\\1/p" /proc/cmdline; }
finish() {
  echo "ostd-vm: exit $1"
  sync
  # -no-reboot on the QEMU side turns the reboot into QEMU's exit.
  reboot -f
}

# Loaded in dependency order: busybox's insmod knows no dependencies.
for m in netfs 9pnet 9pnet_virtio 9p overlay; do
  insmod "/modules/$m.ko" || { echo "ostd-vm: cannot load $m"; finish 90; }
done
mkdir -p /host /ram /root
mount -t 9p -o trans=virtio,version=9p2000.L,ro,cache=loose,msize=512000 hostroot /host ||
  finish 91
mount -t tmpfs -o size=70% ram /ram
mkdir -p /ram/upper /ram/work
mount -t overlay -o lowerdir=/host,upperdir=/ram/upper,workdir=/ram/work root /root || finish 92
mount -t proc proc /root/proc
mount -t sysfs sys /root/sys
mount -t devtmpfs dev /root/dev
mkdir -p /root/dev/pts /root/dev/shm
mount -t devpts devpts /root/dev/pts
mount -t tmpfs shm /root/dev/shm
mount -t tmpfs tmp /root/tmp
mount -t tmpfs run /root/run
# The host's folder for what the guest hands back (logs, test reports), writable.
out=$(arg ostd.out)
if [ -n "$out" ]; then
  mkdir -p "/root$out"
  mount -t 9p -o trans=virtio,version=9p2000.L,msize=512000 out "/root$out" || finish 93
fi

run=$(arg ostd.run)
[ -n "$run" ] || { echo "ostd-vm: no ostd.run= on the kernel command line"; finish 94; }
echo "ostd-vm: up after $(cut -d' ' -f1 /proc/uptime) s; running $run"
chroot /root /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root TERM=dumb \
  OSTD_VM_OUT="$out" /bin/sh "$run"
finish $?
