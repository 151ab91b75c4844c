#!/bin/bash
# The daemon under a real systemd: boots this machine's own /usr in a systemd-nspawn
# container (a fresh, empty /etc and /var, so the package's sysusers and tmpfiles files do
# the set-up), with the files `cmake --install` puts on the box laid over it, and runs
# boot-test-inside.sh there (the host's /etc/alternatives comes along: Debian's BLAS and
# LAPACK libraries are found through it): READY, WATCHDOG, reload, ostdctl, journal fields and a
# watchdog restart. Needs root and systemd-nspawn (systemd-container); exits 77 (skipped)
# without them.
set -euo pipefail
build=$(realpath "$1")
here=$(dirname "$(realpath "$0")")
if [ "$(id -u)" -ne 0 ] || ! command -v systemd-nspawn >/dev/null; then
  echo "SKIP: needs root and systemd-nspawn"; exit 77
fi
work=$(mktemp -d /tmp/ostd-boot-test.XXXXXX)
trap 'rm -rf "$work"' EXIT
DESTDIR="$work/root" cmake --install "$build" --prefix /usr >/dev/null
# The simulated camera's sweep ends after a few seconds; a box's camera does not.
sed -i 's/^frames_per_step = 15$/frames_per_step = 1000000/' "$work/root/etc/ostd/ostd.toml"
grep -q '^frames_per_step = 1000000$' "$work/root/etc/ostd/ostd.toml"
# Debian 12 is merged-/usr: what the package puts in /lib is in /usr/lib.
cp -a "$work/root/lib/." "$work/root/usr/lib/"
mkdir -p "$work/out"
cp "$here/boot-test-inside.sh" "$work/out/inside.sh"
chmod +x "$work/out/inside.sh"

machine="ostd-test-$$"
set +e
timeout 300 systemd-nspawn --quiet --directory=/ --volatile=yes --register=no --keep-unit \
  --console=pipe --machine="$machine" \
  --overlay-ro="/usr:$work/root/usr:/usr" --bind-ro="$work/root/etc/ostd:/etc/ostd" \
  --bind-ro=/etc/alternatives --bind="$work/out:/out" \
  --boot -- systemd.firstboot=off systemd.run=/out/inside.sh \
  systemd.run_success_action=poweroff systemd.run_failure_action=poweroff \
  >"$work/out/console.txt" 2>&1
status=$?
set -e
cat "$work/out/result" 2>/dev/null || true
if [ $status -ne 0 ] || ! grep -q '^done' "$work/out/result" 2>/dev/null ||
   grep -q '^FAIL' "$work/out/result"; then
  echo "systemd-boot-test: failed (nspawn exit $status); the evidence:"
  for f in console.txt status.txt journal.txt watchdog.txt ostdctl.json state.txt; do
    [ -f "$work/out/$f" ] && { echo "--- $f"; tail -40 "$work/out/$f"; }
  done
  exit 1
fi
echo "systemd-boot-test: $(grep -c '^PASS' "$work/out/result") checks passed"
