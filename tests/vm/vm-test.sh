#!/usr/bin/env bash
# `make vm-test`: prepares (or reuses) the guest's kernel, boots it under QEMU with the
# host's root file system, runs the device tests inside, and reports pass or fail with the
# guest's log. See tests/vm/README.md.
#
#   vm-test.sh BUILD_DIR [GTEST_FILTER]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=$(cd "${1:-build}" && pwd)
out="$build/vm-test"
start=$(date +%s)
kdir=$("$here/prepare-kernel.sh" | tail -n 1)
prepared=$(date +%s)
status=0
"$here/run-guest.sh" "$kdir" "$out" "sh $here/guest-tests.sh $build $kdir/root '${2:-*}'" ||
  status=$?
end=$(date +%s)
cat "$out/guest.log"
echo
passed=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) tests\?\..*/\1/p' "$out/guest.log" | tail -n 1)
failed=$(grep -c '^\[  FAILED  \] [A-Za-z]' "$out/guest.log" || true)
skipped=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) tests\?,.*/\1/p' "$out/guest.log" | tail -n 1)
echo "vm-test: kernel $(basename "$kdir"): prepared in $((prepared - start)) s, guest ran $((end - prepared)) s"
echo "vm-test: ${passed:-0} passed, ${failed:-0} failed, ${skipped:-0} skipped; guest log $out/guest.log, report $out/test_vm_devices.xml"
if [ "$status" -ne 0 ]; then
  echo "vm-test: FAILED (guest exit $status)"
  exit 1
fi
echo "vm-test: passed"
