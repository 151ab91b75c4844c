#!/bin/bash
# mmdebstrap's customize hook of build-image.sh: turns the root file system with its
# packages into the box's. ROOT is the root file system being built (outside a chroot).
#
#   customize.sh ROOT BOARD SRC AUTHORIZED_KEYS [ostd|no-ostd]
set -euo pipefail
root=$1; board=$2; src=$3; keys=$4; with=${5:-ostd}
here=$src/firmware
# shellcheck source=boards/qemu-amd64.sh
. "$here/boards/$board.sh"
in_root() { chroot "$root" env DEBIAN_FRONTEND=noninteractive "$@"; }

# The files every image has, then the board's own (firmware/rootfs/common, /BOARD).
for layer in common "$board"; do
  [ -d "$here/rootfs/$layer" ] || continue
  cp -r --no-preserve=ownership "$here/rootfs/$layer/." "$root/"
done
chmod 0440 "$root/etc/sudoers.d/ostd-admin"
chmod 0755 "$root/usr/lib/ostd-image/firstboot"

# The box's config: the board's file is the factory config the service starts from.
install -D -m 0644 "$src/$BOARD_CONFIG" "$root/etc/ostd/ostd.toml"
groups=systemd-journal
[ "$with" = ostd ] && groups=ostd,$groups

# The technician's account: key-only SSH (no password at all: "*" is no valid hash, and
# sshd_config.d/ostd.conf allows only keys), in the group ostd (ostd push, ostdctl) and
# systemd-journal (journalctl), sudo without a password for the rest.
in_root useradd --create-home --groups "$groups" --shell /bin/bash \
  --comment "ostd technician" admin
in_root usermod -p '*' admin
install -d -m 0700 "$root/home/admin/.ssh"
grep -v '^[[:space:]]*\(#\|$\)' "$keys" >"$root/home/admin/.ssh/authorized_keys"
chmod 0600 "$root/home/admin/.ssh/authorized_keys"
in_root chown -R admin:admin /home/admin/.ssh
# admin's logins (SSH: ostd push, ostd receive, Ansible) get umask 002 through pam_umask
# (usr/share/pam-configs/ostd-umask): what admin makes in the state's setgid folders
# (pushed releases, calibrations) is then writable by the group ostd, so the daemon can
# replace it, as admin can replace what the daemon made.
in_root pam-auth-update --package --enable ostd-umask

# The read-mostly root: / and the boot partition read-only, /var/lib/ostd the state
# partition (calibrations, pushed configs, brightness), /tmp, /var/tmp and /var/log (the
# login records) in memory, the journal in memory (journald.conf.d/ostd.conf).
{
  echo "# The ostd image (firmware/): the root stays read-only; /var/lib/ostd is the one"
  echo "# place the box writes to and keeps."
  echo "LABEL=$ROOT_LABEL / ext4 ro,noatime,errors=remount-ro 0 1"
  [ -n "$BOOT_MOUNT" ] && echo "LABEL=$BOOT_LABEL $BOOT_MOUNT vfat ro,nodev,nosuid,noexec,umask=0022 0 2"
  echo "LABEL=OSTDSTATE /var/lib/ostd ext4 rw,noatime,nodev,nosuid,noexec 0 2"
  echo "tmpfs /tmp tmpfs rw,nodev,nosuid,mode=1777,size=25% 0 0"
  echo "tmpfs /var/tmp tmpfs rw,nodev,nosuid,mode=1777,size=10% 0 0"
  echo "tmpfs /var/log tmpfs rw,nodev,nosuid,noexec,mode=0755,size=5% 0 0"
} >"$root/etc/fstab"
mkdir -p "$root/var/lib/ostd"
# systemd makes a unit's StateDirectory= when it first starts, which a read-only root
# does not allow (systemd-logind's /var/lib/systemd/linger): they are made here.
for dir in $(sed -n 's/^StateDirectory=//p' "$root"/lib/systemd/system/*.service | tr ' ' '\n' | sort -u); do
  mkdir -p "$root/var/lib/$dir"
done

# Made on the first boot by ostd-firstboot.service, so that no two boxes share them.
rm -f "$root"/etc/ssh/ssh_host_*_key "$root"/etc/ssh/ssh_host_*_key.pub
# The machine id: mmdebstrap's cleanup leaves /etc/machine-id empty after the hooks, as
# machine-id(5) advises for an image; systemd makes one at boot over the read-only file
# and the first boot commits it.
rm -f "$root/var/lib/dbus/machine-id"
echo ostd >"$root/etc/hostname"
printf '127.0.0.1\tlocalhost\n127.0.1.1\tostd\n::1\tlocalhost ip6-localhost ip6-loopback\n' >"$root/etc/hosts"

# Packages that came from bookworm-backports are pinned there by name, as `make deps`
# does on a development machine: an upgrade takes nothing else from backports.
bpo=$(in_root dpkg-query -W -f '${Package} ${Version}\n' | awk '$2 ~ /bpo12/ {print $1}' | tr '\n' ' ')
if [ -n "$bpo" ]; then
  printf '%s\n' '# The ostd image: only these packages come from bookworm-backports.' \
    "Package: ${bpo% }" 'Pin: release n=bookworm-backports' 'Pin-Priority: 500' \
    >"$root/etc/apt/preferences.d/ostd-bookworm-backports"
fi

in_root systemctl enable systemd-networkd.service systemd-timesyncd.service ostd-firstboot.service
in_root systemctl is-enabled ssh.service >/dev/null
if [ "$with" = ostd ]; then in_root systemctl is-enabled ostd.service >/dev/null; fi

# What the board adds (the Pi's firmware configuration).
if declare -F board_customize >/dev/null; then board_customize "$root"; fi

# Nothing of the build is kept: no package lists, no downloaded packages (the cache
# outside keeps those), no logs.
rm -rf "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/*.bin
find "$root/var/log" -type f -delete
