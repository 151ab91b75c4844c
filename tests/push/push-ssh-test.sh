#!/bin/bash
# `ostd push` through a real OpenSSH server: Debian's sshd on a loopback port with its own
# host key, key-only (a password login is refused), an authorized key made here; the "box"
# is this machine with the push folder and a running daemon (the simulated camera) in a
# temporary folder. Checks a good push applied live, an invalid one refused with the
# validator's messages and the old config still running, bundle checks, a case pushed
# with its config, and a rollback. Exits 77 (skipped) without root or sshd.
set -euo pipefail
build=$(realpath "$1"); src=$(realpath "$2")
ostd=$build/bin/ostd; ostdctl=$build/bin/ostdctl
if [ "$(id -u)" -ne 0 ] || [ ! -x /usr/sbin/sshd ]; then echo "SKIP: needs root and sshd"; exit 77; fi
t=$(mktemp -d /tmp/ostd-push-test.XXXXXX)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$t"; }
trap cleanup EXIT
fails=0; passes=0
check() { local name=$1; shift; if "$@"; then passes=$((passes+1)); echo "PASS $name"; else fails=$((fails+1)); echo "FAIL $name"; fi; }
has() { grep -q -- "$2" "$1"; }

# --- the SSH server: its own host key, key-only, loopback only.
ssh-keygen -q -t ed25519 -N '' -f "$t/host_key"
ssh-keygen -q -t ed25519 -N '' -f "$t/user_key"
cp "$t/user_key.pub" "$t/authorized_keys"; chmod 600 "$t/authorized_keys"
port=$((20000 + $$ % 20000))
mkdir -p /run/sshd
cat > "$t/sshd_config" <<CFG
ListenAddress 127.0.0.1
Port $port
HostKey $t/host_key
AuthorizedKeysFile $t/authorized_keys
PubkeyAuthentication yes
PasswordAuthentication no
KbdInteractiveAuthentication no
PermitRootLogin prohibit-password
UsePAM no
StrictModes no
PidFile $t/sshd.pid
CFG
/usr/sbin/sshd -D -e -f "$t/sshd_config" 2>"$t/sshd.log" & pids+=($!)
echo "[127.0.0.1]:$port $(cut -d' ' -f1-2 "$t/host_key.pub")" > "$t/known_hosts"
cat > "$t/ssh_config" <<CFG
Host box
  HostName 127.0.0.1
  Port $port
  User root
  IdentityFile $t/user_key
  IdentitiesOnly yes
  UserKnownHostsFile $t/known_hosts
  StrictHostKeyChecking yes
CFG
for _ in $(seq 50); do ssh -F "$t/ssh_config" -o BatchMode=yes box true 2>/dev/null && break; sleep 0.2; done
check "the key logs in" ssh -F "$t/ssh_config" -o BatchMode=yes box true
if ssh -F "$t/ssh_config" -o BatchMode=yes -o PubkeyAuthentication=no \
     -o PreferredAuthentications=password,keyboard-interactive box true 2>"$t/pw.txt"; then
  check "a password login is refused" false
else
  check "a password login is refused" has "$t/pw.txt" "Permission denied (publickey)"
fi

# --- the box: a factory config, the push folder, the daemon running current/ostd.toml.
mkdir -p "$t/etc" "$t/push"
sed -e "s|\"calibration/paper-device.yaml\"|\"$src/config/calibration/paper-device.yaml\"|" \
    -e "s|\"cases/example/case.toml\"|\"$src/config/cases/example/case.toml\"|" \
    -e 's|path = "xy-table"|path = "static"|' -e 's|^frames_per_step = 15|frames_per_step = 1000000|' \
    "$src/config/ostd.toml" > "$t/etc/ostd.toml"
ln -s "$t/etc" "$t/push/current"
sock=$t/control.sock
"$ostd" run --config "$t/push/current/ostd.toml" --control-socket "$sock" 2>"$t/daemon.log" & pids+=($!)
for _ in $(seq 300); do "$ostdctl" --socket "$sock" status >/dev/null 2>&1 && break; sleep 0.2; done
status() { "$ostdctl" --socket "$sock" --json status | sed -n "s/.*\"$1\":\([^,}]*\).*/\1/p"; }
push() { timeout 120 "$ostd" push --ssh-config "$t/ssh_config" --remote-ostd "$ostd" \
           --remote-dir "$t/push" --remote-socket "$sock" "$@"; }

# --- a good config: checked on the box, switched, applied by the running daemon.
mkdir -p "$t/laptop"
sed 's/^brightness = 1.0/brightness = 0.5/' "$t/etc/ostd.toml" > "$t/laptop/ostd.toml"
pid_before=$(pgrep -f -- "--control-socket $sock" | head -1)
check "a good config is pushed" push box "$t/laptop/ostd.toml" >"$t/out1.txt" 2>&1
check "the laptop hears the daemon reloaded" has "$t/out1.txt" "the daemon reloaded"
check "the daemon runs it live" test "$(status brightness)" = 0.5
check "without a restart" test "$(pgrep -f -- "--control-socket $sock" | head -1)" = "$pid_before"
check "the previous one is kept" test "$(readlink -f "$t/push/previous")" = "$t/etc"
good=$(readlink -f "$t/push/current")

# --- an invalid config: refused with the validator's FILE:LINE message, nothing switched.
sed -i 's/^fps = 30.0/fps = -3.0/' "$t/laptop/ostd.toml"
if push box "$t/laptop/ostd.toml" >"$t/out2.txt" 2>&1; then check "an invalid config is refused" false
else check "an invalid config is refused" true; fi
check "the laptop sees the validator's message" has "$t/out2.txt" "ostd.toml:[0-9]*: camera.fps"
check "current is unchanged" test "$(readlink -f "$t/push/current")" = "$good"
check "the daemon still runs the good one" test "$(status brightness)" = 0.5
check "no staging folder is left" test -z "$(ls -d "$t"/push/staging-* 2>/dev/null)"

# --- bundles that break the rules, straight to the box's receive.
receive() { ssh -F "$t/ssh_config" box "$ostd" receive --dir "$t/push" --control-socket "$sock" "$@"; }
mkdir -p "$t/evil/x"; echo hi > "$t/evil/x/a.txt"; ln -s /etc/shadow "$t/evil/x/link"
tar -C "$t/evil" -cf "$t/links.tar" x
if receive < "$t/links.tar" >"$t/out3.txt" 2>&1; then check "a bundle with a link is refused" false
else check "a bundle with a link is refused" has "$t/out3.txt" "x/link: a link"; fi
tar -C "$t/evil" -cf "$t/escape.tar" --transform 's|^x/a.txt|../../escaped.txt|' x/a.txt
if receive < "$t/escape.tar" >"$t/out4.txt" 2>&1; then check "a path out of the bundle is refused" false
else check "a path out of the bundle is refused" has "$t/out4.txt" "a path outside the bundle"; fi
check "nothing escaped" test ! -e "$t/escaped.txt"
head -c 5000 /dev/urandom > "$t/evil/big.bin"; tar -C "$t/evil" -cf "$t/big.tar" big.bin
if receive --max-bytes 1000 < "$t/big.tar" >"$t/out5.txt" 2>&1; then check "an oversized bundle is refused" false
else check "an oversized bundle is refused" has "$t/out5.txt" "larger than"; fi
if push box "$t/evil" >"$t/out6.txt" 2>&1; then check "push refuses a link on the laptop" false
else check "push refuses a link on the laptop" has "$t/out6.txt" "a symbolic link"; fi
check "current is still the good one" test "$(readlink -f "$t/push/current")" = "$good"

# --- a case folder with the config that names it; a broken mesh in it is refused.
cp -r "$src/config/cases/example" "$t/laptop/lesson2"
sed -i '0,/^name = .*/s//name = "Lesson 2"/' "$t/laptop/lesson2/case.toml"
sed -e 's/^brightness = 1.0/brightness = 0.5/' -e 's|^case = .*|case = "lesson2/case.toml"|' \
    "$t/etc/ostd.toml" > "$t/laptop/ostd.toml"
echo "ply garbage" > "$t/laptop/lesson2/jaw.ply"
if push box "$t/laptop/ostd.toml" "$t/laptop/lesson2" >"$t/out7.txt" 2>&1; then check "a case with a broken mesh is refused" false
else check "a case with a broken mesh is refused" has "$t/out7.txt" "jaw.ply"; fi
cp "$src/config/cases/example/jaw.ply" "$t/laptop/lesson2/jaw.ply"
check "a case is pushed with its config" push box "$t/laptop/ostd.toml" "$t/laptop/lesson2" >"$t/out8.txt" 2>&1
check "the daemon draws the new case" test "$(status case)" = '"Lesson 2"'

# --- rollback: the previous config runs again.
check "rollback" push --rollback box >"$t/out9.txt" 2>&1
check "rollback restores the previous config" test "$(readlink -f "$t/push/current")" = "$good"
check "and the daemon runs it" test "$(status case | grep -c Lesson)" = 0

echo "$passes passed, $fails failed"
if [ "$fails" -ne 0 ]; then
  for f in "$t"/out2.txt "$t"/out*.txt; do echo "--- $f"; cat "$f"; done; tail -20 "$t/daemon.log"; exit 1
fi
