#!/bin/bash
# make image-test: boots the qemu-amd64 image under QEMU without KVM and checks the box
# from the host, over SSH forwarded on 127.0.0.1 only, as a technician would reach it:
#
#   firmware/image-test.sh IMAGE KEY OSTD_BIN WORK_DIR
#
# IMAGE was built with KEY.pub as its authorized key; OSTD_BIN is the host's ostd (for
# `ostd push`). Every check asserts; the run ends with "N passed, M failed" and exits 1
# on a failure, leaving the boxes' consoles and journals in WORK_DIR.
set -euo pipefail
[ $# -eq 4 ] || { echo "usage: $0 IMAGE KEY OSTD_BIN WORK_DIR" >&2; exit 2; }
image=$(realpath "$1"); key=$(realpath "$2"); ostd=$(realpath "$3"); t=$4
here=$(cd "$(dirname "$0")" && pwd); src=$(cd "$here/.." && pwd)
rm -rf "$t"; mkdir -p "$t"; t=$(realpath "$t")
# Bounds on waiting, not timings: a box under QEMU's emulation boots in about 1.5 minutes
# on the 2-core machine; the bound only decides when a box that never comes is a failure.
BOOT_BOUND_S=${OSTD_IMAGE_BOOT_BOUND_S:-900}

declare -A qemu_pid=() port=()
base_port=$((20000 + $$ % 20000))
cleanup() {
  for n in box1 box2; do ssh -F "$t/ssh_config" -O exit "$n" 2>/dev/null || true; done
  for n in "${!qemu_pid[@]}"; do kill -9 "${qemu_pid[$n]}" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT
# shellcheck source=firmware/checks.sh
source "$(dirname "$0")/checks.sh"
# Runs a command with its output in FILE (so that a check's own line is not in there).
run_to() { local f=$1; shift; "$@" >"$f" 2>&1; }
hasnt() { ! grep -q -- "$2" "$1"; }
log() { echo "image-test: $(date -u +%H:%M:%S) $*"; }

# --- SSH as the technician: user admin with the build's key; the host key is learnt on
# the first login and must stay the same from then on (it is made on the first boot).
cat >"$t/ssh_config" <<CFG
Host box1 box2
  HostName 127.0.0.1
  User admin
  IdentityFile $key
  IdentitiesOnly yes
  UserKnownHostsFile $t/known_hosts
  StrictHostKeyChecking accept-new
  BatchMode yes
  ConnectTimeout 60
  ServerAliveInterval 15
  ServerAliveCountMax 8
  # One connection per box for all the checks: under emulation a login costs seconds.
  ControlMaster auto
  ControlPath $t/ssh-%n
  ControlPersist 1800
Host box1
  Port $base_port
  HostKeyAlias ostd-box1
Host box2
  Port $((base_port + 1))
  HostKeyAlias ostd-box2
CFG
on() { local box=$1; shift; ssh -F "$t/ssh_config" "$box" "$@"; }

boot() {
  local box=$1
  "$here/qemu-box.sh" "$image" "$t" "$box" "$(sed -n "/^Host $box\$/,/Port/s/ *Port //p" "$t/ssh_config")" \
    >"$t/$box.qemu.log" 2>&1 &
  qemu_pid[$box]=$!
}
# Waits until the box takes an SSH login, QEMU dies or the bound passes.
wait_ssh() {
  local box=$1 deadline=$(( $(date +%s) + BOOT_BOUND_S ))
  while [ "$(date +%s)" -lt "$deadline" ]; do
    kill -0 "${qemu_pid[$box]}" 2>/dev/null || { log "$box: QEMU ended"; cat "$t/$box.qemu.log"; return 1; }
    on "$box" true 2>/dev/null && return 0
    sleep 3
  done
  log "$box: no SSH login within ${BOOT_BOUND_S} s"; return 1
}
# Waits until ostd.service is active: for Type=notify that is once READY=1 came.
wait_active() {
  local box=$1 deadline=$(( $(date +%s) + BOOT_BOUND_S )) state
  while [ "$(date +%s)" -lt "$deadline" ]; do
    state=$(on "$box" systemctl show -P ActiveState ostd.service 2>/dev/null || true)
    [ "$state" = active ] && return 0
    [ "$state" = failed ] && { log "$box: ostd.service failed"; return 1; }
    sleep 3
  done
  return 1
}
main_pid() { on "$1" systemctl show -P MainPID ostd.service; }
# Waits until ostd.service runs again under another main process than $2.
wait_restarted() {
  local box=$1 old=$2 deadline=$(( $(date +%s) + BOOT_BOUND_S )) pid
  while [ "$(date +%s)" -lt "$deadline" ]; do
    pid=$(main_pid "$box" 2>/dev/null || echo 0)
    if [ "$pid" != 0 ] && [ "$pid" != "$old" ] &&
       [ "$(on "$box" systemctl show -P ActiveState ostd.service)" = active ]; then return 0; fi
    sleep 2
  done
  return 1
}
# A field of `ostdctl --json status` on the box.
status_field() {
  on "$1" ostdctl --json status | python3 -c "import json,sys; v=json.load(sys.stdin)['status'].get('$2'); print(v if not isinstance(v,(dict,list)) else json.dumps(v))"
}
# Owner, group and mode of a path on the box (quoted for the remote shell: ssh joins its
# arguments into one command line).
owner_mode() { on "$1" "stat -c '%U %G %A' '$2'"; }
# The daemon reports no problem with its calibration (None: the status has no such key).
no_calibration_problem() { [ "$(status_field "$1" calibration_problem)" = None ]; }
save_journal() { on "$1" sudo journalctl -b --no-pager >"$t/$1.journal.txt" 2>&1 || true; }
push() { timeout 300 "$ostd" push --ssh-config "$t/ssh_config" "$@"; }

# ======================================================================================
log "booting box1 from $image"
boot box1
check "box1 boots and takes the authorized key over SSH" wait_ssh box1
if [ "$fails" -ne 0 ]; then tail -50 "$t/box1.console"; echo "$passes passed, $fails failed"; exit 1; fi
log "box1 is up"

# --- Key-only SSH.
if ssh -F "$t/ssh_config" -S none -o PubkeyAuthentication=no \
     -o PreferredAuthentications=password,keyboard-interactive box1 true 2>"$t/pw.txt"; then
  check "a password login is refused" false
else
  check "a password login is refused" has "$t/pw.txt" "Permission denied (publickey)"
fi
if ssh -F "$t/ssh_config" -S none -o User=root box1 true 2>"$t/root.txt"; then
  check "root does not log in" false
else
  check "root does not log in" has "$t/root.txt" "Permission denied"
fi

# --- The service: READY, hardened, running the board's config.
check "ostd.service comes up (Type=notify: active once READY=1 came)" wait_active box1
check "ostd.service is Type=notify" test "$(on box1 systemctl show -P Type ostd.service)" = notify
check "the daemon runs as the user ostd" test "$(on box1 ps -o user= -p "$(main_pid box1)")" = ostd
on box1 ostdctl status >"$t/status1.txt" 2>&1 || true
check "ostdctl status answers over SSH" has "$t/status1.txt" "tracking"
check "the daemon tracks the simulated marker" test "$(status_field box1 tracking_state)" = tracking
check "it runs the board's config from /etc/ostd" \
  test "$(status_field box1 config_resolved)" = /etc/ostd/ostd.toml
on box1 cat /etc/ostd/ostd.toml >"$t/box-ostd.toml"
check "/etc/ostd/ostd.toml is board/qemu-amd64/ostd.toml" cmp -s "$t/box-ostd.toml" "$src/board/qemu-amd64/ostd.toml"
check "the calibration was copied into the store" \
  test "$(status_field box1 calibration)" = /var/lib/ostd/calibration/device.yaml
on box1 systemctl --failed --no-legend --plain >"$t/failed.txt" 2>&1 || true
check "no unit failed on the box" test ! -s "$t/failed.txt"

# --- The read-mostly root and the first boot.
check "the root is mounted read-only" test "$(on box1 findmnt -no OPTIONS / | cut -d, -f1)" = ro
check "root cannot write to it" bash -c "! ssh -F '$t/ssh_config' box1 sudo touch /ostd-write-test 2>/dev/null"
check "/var/lib/ostd is the state partition, writable" \
  test "$(on box1 findmnt -no LABEL,OPTIONS /var/lib/ostd | awk '{print $1, substr($2,1,2)}')" = "OSTDSTATE rw"
check "/tmp is in memory" test "$(on box1 findmnt -no FSTYPE /tmp)" = tmpfs
id1=$(on box1 cat /etc/machine-id)
check "the first boot made a machine id" bash -c "[[ '$id1' =~ ^[0-9a-f]{32}$ ]]"
check "and wrote it to the root" bash -c "! ssh -F '$t/ssh_config' box1 mountpoint -q /etc/machine-id"
check "the host name comes from it" test "$(on box1 hostname)" = "ostd-${id1:0:6}"
check "the first boot made the SSH host keys" on box1 test -s /etc/ssh/ssh_host_ed25519_key.pub

# --- ostd push over SSH: a good config applied live, an invalid one refused, rollback.
mkdir -p "$t/laptop"
sed 's/^fps = 5.0/fps = 4.0/' "$t/box-ostd.toml" >"$t/laptop/ostd.toml"
pid_before=$(main_pid box1)
check "a good config is pushed" run_to "$t/push1.txt" push box1 "$t/laptop/ostd.toml"
check "the laptop hears the daemon reloaded" has "$t/push1.txt" "the daemon reloaded"
version=$(sed -n 's/.*switched to .*(version \([^)]*\)).*/\1/p' "$t/push1.txt")
check "the daemon runs the pushed config" test -n "$version" -a "$(status_field box1 config_version)" = "$version"
check "without a restart" test "$(main_pid box1)" = "$pid_before"
good=$(on box1 readlink -f /var/lib/ostd/push/current)
check "the factory config is kept as previous" test "$(on box1 readlink -f /var/lib/ostd/push/previous)" = /etc/ostd

sed -i 's/^fps = 4.0/fps = -3.0/' "$t/laptop/ostd.toml"
if push box1 "$t/laptop/ostd.toml" >"$t/push2.txt" 2>&1; then check "an invalid config is refused" false
else check "an invalid config is refused" true; fi
check "the laptop sees the box's FILE:LINE message" has "$t/push2.txt" "ostd.toml:[0-9]*: camera.fps"
check "current is unchanged" test "$(on box1 readlink -f /var/lib/ostd/push/current)" = "$good"
check "the daemon still runs the good one" test "$(status_field box1 config_version)" = "$version"
check "and was not restarted" test "$(main_pid box1)" = "$pid_before"

check "ostd push --rollback" run_to "$t/push3.txt" push --rollback box1
check "rollback switches back to the factory config" \
  test "$(on box1 readlink -f /var/lib/ostd/push/current)" = /etc/ostd
check "and the daemon runs it" test "$(status_field box1 config_version)" != "$version"

# --- The state that the daemon (user ostd) and the technician (admin) both write: the
# package's tmpfiles make its folders the group ostd's with the setgid bit, and the
# image gives admin's logins umask 002, so that what one of them writes the other can
# replace. Without that, a calibration admin wrote (owner admin, group admin) would leave
# the daemon's user unable to take the store's lock or add to its history.
cal=/var/lib/ostd/calibration/device.yaml
check "admin's SSH sessions have umask 002" test "$(on box1 umask)" = 0002
for d in /var/lib/ostd/calibration /var/lib/ostd/calibration/history /var/lib/ostd/push /var/lib/ostd/push/releases; do
  check "$d is the group ostd's, setgid, not for others" test "$(owner_mode box1 "$d")" = "ostd ostd drwxrws---"
done
check "the release admin pushed is the group ostd's to write" \
  test "$(owner_mode box1 "$good")" = "admin ostd drwxrwsr-x"
check "admin writes a calibration over SSH, without sudo" \
  run_to "$t/cal-admin.txt" on box1 ostd calibrate camera --import "$cal" --base "$cal" --out "$cal"
check "it is admin's, in the group ostd" test "$(owner_mode box1 "$cal")" = "admin ostd -rw-r--r--"
check "and so is its history entry" \
  test -z "$(on box1 find /var/lib/ostd/calibration/history -type f ! -group ostd)"
check "the daemon's user then rolls the store back" \
  run_to "$t/cal-ostd.txt" on box1 sudo -u ostd ostd calibration rollback previous --config /etc/ostd/ostd.toml
check "and admin rolls back what the daemon's user wrote" \
  run_to "$t/cal-admin2.txt" on box1 ostd calibration rollback previous --config /etc/ostd/ostd.toml
check "the daemon took the calibration admin wrote" no_calibration_problem box1

# --- systemd restarts a killed daemon, and a hung one through the watchdog.
pid=$(main_pid box1)
on box1 sudo systemctl kill --signal=SIGKILL ostd.service
check "a daemon killed with SIGKILL is restarted" wait_restarted box1 "$pid"
pid=$(main_pid box1)
on box1 sudo kill -STOP "$pid"
check "a daemon hung with SIGSTOP is restarted by the watchdog" wait_restarted box1 "$pid"
on box1 sudo journalctl -u ostd.service --no-pager >"$t/restarts.txt" 2>&1 || true
check "the journal names the watchdog" has "$t/restarts.txt" "Watchdog timeout"

# --- Power cut while calibrations are written: a readable calibration after the boot.
# The daemon's user writes them, as a recalibration on the box does; each rollback
# rewrites the current file and the history (temporary file, fsync, rename, fsync).
on box1 sudo -u ostd ostd calibrate camera --import "$cal" --base "$cal" --out "$cal" >/dev/null
on box1 "sudo -u ostd sh -c 'while :; do ostd calibration rollback previous --config /etc/ostd/ostd.toml >/dev/null 2>&1; done' </dev/null >/dev/null 2>&1 &"
n0=$(on box1 ls /var/lib/ostd/calibration/history | wc -l)
deadline=$(( $(date +%s) + BOOT_BOUND_S ))
while [ "$(on box1 ls /var/lib/ostd/calibration/history | wc -l)" -lt $((n0 + 3)) ] &&
      [ "$(date +%s)" -lt "$deadline" ]; do sleep 1; done
check "calibrations are being written" test "$(on box1 ls /var/lib/ostd/calibration/history | wc -l)" -ge $((n0 + 3))
save_journal box1
log "cutting box1's power"
ssh -F "$t/ssh_config" -O exit box1 2>/dev/null || true
kill -9 "${qemu_pid[box1]}"; wait "${qemu_pid[box1]}" 2>/dev/null || true
boot box1
check "box1 boots again after the power cut (same host key)" wait_ssh box1
check "ostd.service comes up again" wait_active box1
on box1 ostd calibration show >"$t/cal-show.txt" 2>&1 && ok=1 || ok=0
check "the current calibration is readable" test "$ok" = 1
check "it is one of the written ones" grep -Eq "method: \"?(paper-table-1|camera-import-opencv)" "$t/cal-show.txt"
check "the daemon loaded it" no_calibration_problem box1
check "no half-written file is left in the store" \
  test -z "$(on box1 find /var/lib/ostd/calibration -name '.*.tmp-*')"
check "the machine id survived" test "$(on box1 cat /etc/machine-id)" = "$id1"

# --- A classroom: the playbook pushes a case to two booted boxes at once, with the same
# checks, and reports per box what was applied and what was refused.
log "booting box2"
boot box2
check "box2 boots" wait_ssh box2
check "its ostd.service comes up" wait_active box2
check "the two boxes have machine ids of their own" test "$(on box2 cat /etc/machine-id)" != "$id1"
printf '%s\n' '[boxes]' box1 box2 '[boxes:vars]' "ansible_ssh_common_args=-F $t/ssh_config" \
  >"$t/inventory.ini"
playbook() {
  ANSIBLE_CONFIG=$here/ansible/ansible.cfg timeout 900 ansible-playbook -i "$t/inventory.ini" \
    "$here/ansible/push.yml" "$@"
}
result() { python3 -c "import json; r=json.load(open('$1')); print(r['$2']['result'])"; }
mkdir -p "$t/class"
cp -r "$src/config/cases/example" "$t/class/lesson2"
sed -i '0,/^name = .*/s//name = "Lesson 2"/' "$t/class/lesson2/case.toml"
sed 's|^case = .*|case = "lesson2/case.toml"|' "$t/box-ostd.toml" >"$t/class/ostd.toml"
items="{\"ostd_items\": [\"$t/class/ostd.toml\", \"$t/class/lesson2/\"], \"ostd_report\": \"$t/report1.json\"}"
check "the playbook pushes the case to both boxes" run_to "$t/ansible1.txt" playbook -e "$items"
check "the report says box1 applied it" test "$(result "$t/report1.json" box1)" = applied
check "the report says box2 applied it" test "$(result "$t/report1.json" box2)" = applied
check "box1 draws the pushed case" test "$(status_field box1 case)" = "Lesson 2"
check "box2 draws the pushed case" test "$(status_field box2 case)" = "Lesson 2"

# The same push where one box cannot take it: the config names a calibration only box1
# has. box1 applies it, box2 refuses it with check-config's message and keeps its case.
on box1 sudo -u ostd cp /var/lib/ostd/calibration/device.yaml /var/lib/ostd/calibration/lesson3.yaml
sed -e 's|^calibration = .*|calibration = "/var/lib/ostd/calibration/lesson3.yaml"|' \
    -e 's|^fps = 5.0|fps = 4.0|' "$t/class/ostd.toml" >"$t/class/lesson3.toml"
mkdir -p "$t/class/l3"; cp "$t/class/lesson3.toml" "$t/class/l3/ostd.toml"
items="{\"ostd_items\": [\"$t/class/l3/ostd.toml\"], \"ostd_report\": \"$t/report2.json\"}"
if playbook -e "$items" >"$t/ansible2.txt" 2>&1; then check "a run where a box refused fails" false
else check "a run where a box refused fails" true; fi
check "the report says box1 applied it" test "$(result "$t/report2.json" box1)" = applied
check "the report says box2 refused it" test "$(result "$t/report2.json" box2)" = refused
check "with the box's message naming the file" \
  python3 -c "import json,sys; m=json.load(open('$t/report2.json'))['box2']['messages']; sys.exit(0 if any('lesson3.yaml' in x for x in m) else 1)"
check "box1 runs the new config" test "$(status_field box1 calibration)" = /var/lib/ostd/calibration/lesson3.yaml
check "box2 still runs its own" test "$(status_field box2 calibration)" = /var/lib/ostd/calibration/device.yaml
check "and still draws the case" test "$(status_field box2 case)" = "Lesson 2"
check "the playbook rolls box1 back" run_to "$t/ansible3.txt" playbook -l box1 -e ostd_rollback=true -e "ostd_report=$t/report3.json"
check "box1 runs the previous config again" test "$(status_field box1 calibration)" = /var/lib/ostd/calibration/device.yaml

save_journal box1; save_journal box2
echo "$passes passed, $fails failed"
[ "$fails" -eq 0 ]
