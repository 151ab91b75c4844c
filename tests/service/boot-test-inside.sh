#!/bin/sh
# Runs as the container's systemd.run= unit, under the real systemd that booted it (see
# systemd-boot-test.sh). Writes PASS/FAIL lines to /out/result and the evidence beside it.
out=/out
result=$out/result
: > "$result"
check() { # NAME CONDITION...
  name=$1; shift
  if "$@"; then echo "PASS $name" >> "$result"; else echo "FAIL $name" >> "$result"; fi
}
prop() { systemctl show ostd -p "$1" --value; }

# A short watchdog, so that a feed and a hang are seen within seconds.
mkdir -p /etc/systemd/system/ostd.service.d
printf '[Service]\nWatchdogSec=3s\n' > /etc/systemd/system/ostd.service.d/test.conf
systemctl daemon-reload

id ostd > $out/id.txt 2>&1
check "sysusers made the static user ostd" id ostd
ls -la /var/lib/ostd /var/lib/ostd/push /var/lib/ostd/calibration > $out/state.txt 2>&1
check "tmpfiles seeded the calibration store" test -s /var/lib/ostd/calibration/device.yaml
check "tmpfiles pointed push/current at /etc/ostd" test "$(readlink /var/lib/ostd/push/current)" = /etc/ostd

# Type=notify: start returns once READY=1 came (the first picture is on the display).
timeout 90 systemctl start ostd
check "the service became active (READY=1)" test "$(prop ActiveState)" = active
if [ "$(prop ActiveState)" != active ]; then
  journalctl -u ostd --no-pager > $out/journal.txt 2>&1
  systemctl status ostd --no-pager > $out/status.txt 2>&1
  echo done >> "$result"
  exit 1
fi
pid1=$(prop MainPID)
wd1=$(prop WatchdogTimestampMonotonic)
sleep 4
wd2=$(prop WatchdogTimestampMonotonic)
echo "watchdog timestamps $wd1 $wd2" > $out/watchdog.txt
check "the frame loop fed the watchdog (WATCHDOG=1)" test "${wd2:-0}" -gt "${wd1:-0}"
check "the daemon runs as user ostd" test "$(ps -o user= -p "$pid1")" = ostd

ostdctl --json status > $out/ostdctl.json 2>&1
check "ostdctl status answers on /run/ostd/control.sock" grep -q '"tracking_state"' $out/ostdctl.json

systemctl reload ostd
sleep 2
check "systemctl reload keeps the service active" test "$(prop ActiveState)" = active
check "the same process reloaded (no restart)" test "$(prop MainPID)" = "$pid1"

journalctl -u ostd -o json --no-pager > $out/journal.json 2>&1
check "the journal has status entries with OSTD_FPS" grep -q '"OSTD_FPS"' $out/journal.json
check "the journal has OSTD_TRACKING_STATE" grep -q '"OSTD_TRACKING_STATE"' $out/journal.json
check "the journal has OSTD_LATENCY_P50_MS" grep -q '"OSTD_LATENCY_P50_MS"' $out/journal.json
check "the journal logged the reload" grep -q 'ostd: reloaded' $out/journal.json

# A hung loop: the process stops answering, the watchdog kills it, Restart= brings it back.
kill -STOP "$pid1"
i=0
while [ "$i" -lt 60 ] && { [ "$(prop NRestarts)" = 0 ] || [ "$(prop ActiveState)" != active ]; }; do
  sleep 1; i=$((i + 1))
done
check "a hung frame loop was restarted by the watchdog" test "$(prop NRestarts)" -ge 1
check "the restarted service is active again" test "$(prop ActiveState)" = active
check "with a new process" test "$(prop MainPID)" != "$pid1"
journalctl -u ostd --no-pager > $out/journal.txt 2>&1
systemctl status ostd --no-pager > $out/status.txt 2>&1
echo done >> "$result"
