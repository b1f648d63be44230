#!/usr/bin/env bash
# tools/vng_run.sh - run a command inside a throw-away virtme-ng guest that has vcan0 (CAN FD).
#
#   tools/vng_run.sh [--rwdir DIR]... [--kernel VMLINUZ] [--memory 1G] [--cpus 2] -- CMD [ARG...]
#
# The guest (virtme-ng, QEMU TCG: this machine has no usable KVM) boots the host's Debian kernel with the
# host's root filesystem shared read-only over 9p (copy-on-write: guest writes vanish), loads vcan, creates
# vcan0 with mtu 72 (CAN FD) and txqueuelen 1000, brings it up, then runs CMD as root in the current
# directory. Only the --rwdir directories (created if missing) are shared writable: results, logs and
# reports come back through them. Exit status: CMD's (or 125 when the guest could not run it).
#
# Environment: THMB_*, HIL_*, PY, PYTHONPATH and CAN_* variables are passed into the guest; VNG_KERNEL
# overrides the kernel (default /boot/vmlinuz-$(uname -r) if it exists, else the newest /boot/vmlinuz-*).
# Under TCG a boot takes about 10-20 s and CPU-bound work runs several times slower than natively:
# assert in cycles, report microseconds (docs/hil.md).
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
rwdirs=()
kernel=${VNG_KERNEL:-}
memory=1G
cpus=2
while (($#)); do
  case $1 in
    --rwdir) rwdirs+=("$(mkdir -p "$2" && cd "$2" && pwd)"); shift 2 ;;
    --kernel) kernel=$2; shift 2 ;;
    --memory) memory=$2; shift 2 ;;
    --cpus) cpus=$2; shift 2 ;;
    --) shift; break ;;
    -h|--help) sed -n '2,18p' "$0"; exit 0 ;;
    *) break ;;
  esac
done
if (($# == 0)); then
  echo "vng_run: no command (usage: tools/vng_run.sh [--rwdir DIR] -- CMD...)" >&2
  exit 2
fi
if [[ -z $kernel ]]; then
  if [[ -e /boot/vmlinuz-$(uname -r) ]]; then
    kernel=/boot/vmlinuz-$(uname -r)
  else
    kernel=$(ls -1 /boot/vmlinuz-* 2>/dev/null | sort -V | tail -n 1 || true)
  fi
fi
if [[ -z $kernel || ! -r $kernel ]]; then
  echo "vng_run: no guest kernel found (apt-get install linux-image-amd64, or set VNG_KERNEL)" >&2
  exit 125
fi
export PATH="$root/.venv/bin:$PATH"   # vng calls virtme-run from the same venv
if ! command -v vng >/dev/null; then
  echo "vng_run: vng not found (pip install virtme-ng, see requirements.txt)" >&2
  exit 125
fi

# The guest runs a script written here; it needs a writable place the guest also sees: the first rwdir.
if ((${#rwdirs[@]} == 0)); then
  rwdirs+=("$(mktemp -d /tmp/vng_run.XXXXXX)")
fi
script="${rwdirs[0]}/.vng_run.$$.sh"
{
  echo "#!/bin/bash"
  echo "set -e"
  env | grep -E '^(THMB_|HIL_|PY=|PYTHONPATH=|CAN_)' | sed -e 's/^\([^=]*\)=\(.*\)$/export \1=\x27\2\x27/' || true
  echo "export PATH='$PATH' PYTHONDONTWRITEBYTECODE=1 HOME=/tmp"
  echo "modprobe vcan"
  echo "ip link add dev vcan0 type vcan"
  echo "ip link set vcan0 mtu 72"
  echo "ip link set vcan0 txqueuelen 1000"
  echo "ip link set up vcan0"
  echo "cd '$PWD'"
  echo "set +e"
  printf '%q ' "$@"
  echo
  echo 'rc=$?'
  echo 'exit $rc'
} > "$script"
chmod +x "$script"

args=(--run "$kernel" --disable-kvm --force-9p --memory "$memory" --cpus "$cpus" --user root)
for d in "${rwdirs[@]}"; do
  args+=(--rwdir "$d")
done
t0=$(date +%s.%N)
set +e
vng "${args[@]}" --exec "bash $script" </dev/null
rc=$?
set -e
t1=$(date +%s.%N)
rm -f "$script"
echo "vng_run: guest ($(basename "$kernel"), TCG, $cpus vCPU, $memory) exit $rc after $(awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.1f", b-a}') s (boot + command)" >&2
exit $rc
