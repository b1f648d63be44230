#!/usr/bin/env bash
# tools/hil.sh [PYTEST ARGS...] - the virtual-CAN hardware-in-the-loop suite (test/hil), run by `make hil`.
#
# Where the kernel has SocketCAN and vcan (AF_CAN opens and vcan0 is up with mtu 72, or root can create it
# with modprobe vcan + ip link), pytest runs directly on vcan0. Otherwise (this project's CI machines: the
# kernel has no CONFIG_CAN) it runs inside a throw-away virtme-ng guest (tools/vng_run.sh) with the Debian
# kernel. HIL_GUEST=1 forces the guest. Results in $HIL_OUT (default out/hil): junit.xml, pytest.log, and one
# directory per test with its candump logs, reports and the monitor's stdout/stderr. The last line printed
# is pytest's closing line.
set -uo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
HIL_OUT=${HIL_OUT:-$PWD/out/hil}
export HIL_OUT THMB_HIL_REQUIRE=1
rm -rf "$HIL_OUT"
mkdir -p "$HIL_OUT"

have_native_vcan() {
  [[ ${HIL_GUEST:-0} == 1 ]] && return 1
  "$PY" -c 'import socket; socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()' 2>/dev/null || return 1
  if ! ip link show vcan0 >/dev/null 2>&1; then
    [[ $(id -u) -eq 0 ]] || return 1
    modprobe vcan 2>/dev/null || true
    ip link add dev vcan0 type vcan 2>/dev/null || return 1
  fi
  if [[ $(cat /sys/class/net/vcan0/mtu 2>/dev/null) != 72 ]]; then
    [[ $(id -u) -eq 0 ]] || return 1
    ip link set vcan0 down 2>/dev/null; ip link set vcan0 mtu 72 || return 1
  fi
  if ! ip link show vcan0 | grep -q ',UP'; then
    [[ $(id -u) -eq 0 ]] || return 1
    ip link set vcan0 txqueuelen 1000 2>/dev/null || true
    ip link set up vcan0 || return 1
  fi
  return 0
}

# Phase 1 (here, natively): the in-process references the bus runs are compared with.
t0=$(date +%s)
if ! "$PY" test/hil/prepare.py "$HIL_OUT" > "$HIL_OUT/prepare.log" 2>&1; then
  cat "$HIL_OUT/prepare.log"
  echo "hil: preparing the in-process references failed"
  exit 1
fi

# Phase 2: the bus tests, on native vcan0 or in the guest.
mexpr="not post"
for a in "$@"; do [[ $a == soak ]] && mexpr="soak"; done
user_args=()
skip_next=0
for a in "$@"; do   # -m EXPR from the caller replaces the default marker expression
  if ((skip_next)); then mexpr=$a; skip_next=0; continue; fi
  if [[ $a == -m ]]; then skip_next=1; continue; fi
  user_args+=("$a")
done
pytest_args=(-m pytest -p no:cacheprovider -q -rfEsP test/hil -m "$mexpr" --junitxml="$HIL_OUT/junit.xml" "${user_args[@]}")
if have_native_vcan; then
  echo "hil: native vcan0 ($(uname -r))"
  "$PY" "${pytest_args[@]}" 2>&1 | tee "$HIL_OUT/pytest.log"
  rc=${PIPESTATUS[0]}
else
  echo "hil: no vcan in this kernel ($(uname -r)): running the bus tests in a virtme-ng guest (TCG)"
  bash tools/vng_run.sh --rwdir "$HIL_OUT" -- bash -c "$(printf '%q ' "$PY" "${pytest_args[@]}") > $(printf '%q' "$HIL_OUT/pytest.log") 2>&1"
  rc=$?
  if [[ -f $HIL_OUT/pytest.log ]]; then
    cat "$HIL_OUT/pytest.log"
  else
    echo "hil: the guest produced no pytest.log (exit $rc)"
  fi
fi
bus_line=$(tail -n 1 "$HIL_OUT/pytest.log" 2>/dev/null)

# Phase 3 (here): reports rebuilt from the logged bus answers vs the in-process reports.
post_rc=0
if [[ $mexpr == "not post" && ${#user_args[@]} -eq 0 ]]; then
  "$PY" -m pytest -p no:cacheprovider -q -rfEs test/hil -m post --junitxml="$HIL_OUT/junit-post.xml" 2>&1 | tee "$HIL_OUT/pytest-post.log"
  post_rc=${PIPESTATUS[0]}
fi
echo "hil: $(( $(date +%s) - t0 )) s in total (prepare + bus tests + host checks), results in $HIL_OUT"
echo "hil: bus tests: $bus_line"
if [[ -f $HIL_OUT/pytest-post.log ]]; then
  tail -n 1 "$HIL_OUT/pytest-post.log"
else
  echo "hil: host checks skipped (pytest arguments given: $*)"
fi
(( rc == 0 && post_rc == 0 ))
