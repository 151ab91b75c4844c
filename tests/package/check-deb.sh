#!/bin/bash
# What `make deb` checks on the package it built: lintian (errors and warnings fail; the
# overrides in debian/ostd.lintian-overrides say why each one is there), the files the box
# needs at the paths the unit and the tmpfiles name, /etc/ostd/ostd.toml as a conffile, the
# sysusers/tmpfiles/systemd integration in the maintainer scripts, and no AprilTag in the
# shipped daemon.
set -euo pipefail
deb=$1
fail() { echo "check-deb: FAIL: $*"; exit 1; }
lintian --fail-on error,warning --display-info "$deb" || fail "lintian"
listing=$(dpkg-deb -c "$deb")
for path in ./usr/bin/ostd ./usr/bin/ostdctl ./etc/ostd/ostd.toml \
            ./lib/systemd/system/ostd.service ./usr/lib/sysusers.d/ostd.conf \
            ./usr/lib/tmpfiles.d/ostd.conf ./lib/udev/rules.d/60-ostd.rules \
            ./usr/share/ostd/calibration/paper-device.yaml \
            ./usr/share/ostd/cases/example/case.toml ./usr/share/doc/ostd/README.md.gz; do
  grep -q " $path\$" <<<"$listing" || fail "$path is not in the package"
done
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
dpkg-deb -e "$deb" "$work/control"
dpkg-deb -x "$deb" "$work/root"
grep -qx /etc/ostd/ostd.toml "$work/control/conffiles" || fail "/etc/ostd/ostd.toml is not a conffile"
grep -q systemd-sysusers "$work/control/postinst" || fail "postinst does not create the user"
grep -q systemd-tmpfiles "$work/control/postinst" || fail "postinst does not create /var/lib/ostd"
grep -q 'deb-systemd-helper' "$work/control/postinst" || fail "postinst does not enable ostd.service"
if readelf -d "$work/root/usr/bin/ostd" | grep -qi apriltag; then fail "ostd links AprilTag"; fi
# (CLI11 prints the top-level help for `ostd bench --help` even without the subcommand, so
# the subcommand list is what tells.)
help=$("$work/root/usr/bin/ostd" --help)
grep -q '^  bench ' <<<"$help" && fail "the shipped ostd has ostd bench"
"$work/root/usr/bin/ostd" check-config "$work/root/etc/ostd/ostd.toml" >"$work/check.txt" 2>&1 ||
  grep -q 'device.yaml' "$work/check.txt" || fail "the factory config: $(cat "$work/check.txt")"
echo "check-deb: $deb is complete, lintian clean"
