# The pass/fail bookkeeping of the image checks (image-test.sh, check-rpi4-image.sh),
# sourced by both: each check names what it asserts, and the script's end says how many
# held.
fails=0
passes=0
# check NAME COMMAND...: COMMAND's exit status decides.
check() {
  local name=$1
  shift
  if "$@"; then
    passes=$((passes + 1))
    echo "PASS $name"
  else
    fails=$((fails + 1))
    echo "FAIL $name"
  fi
}
# has FILE PATTERN: FILE holds a line matching PATTERN.
has() { grep -q -- "$2" "$1"; }
