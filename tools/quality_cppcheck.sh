#!/usr/bin/env bash
# tools/quality_cppcheck.sh - the cppcheck part of `make analyze` (mk/quality.mk sets the variables below).
#
# One run per program, so that the cross-translation-unit rules (2.3-2.5, 5.x, 8.4-8.7) see what that program
# links; each run has its own suppression list (the entries of tools/cppcheck-suppressions.txt that can apply
# to its files) and the MISRA C:2012 addon (tools/cppcheck-misra.json):
#   1. the target library and image: core, hand-written CAN code, Cortex-M4 port, as the 32-bit ARM target
#      (--platform=arm32-wchar_t4); every finding is reported.
#   2. the Linux daemon: core, hand-written CAN code, Linux port, as a 64-bit Unix program (--platform=unix64);
#      only findings located in the Linux port are reported (the rest is run 1's). They fail the gate like
#      run 1's; LINUX_REPORT_ONLY=1 (make analyze Q_LINUX_REPORT_ONLY=1) lists them without failing.
#   3. the cantools-generated codec: cppcheck's own checks only (no MISRA: it is generated, see docs/misra.md);
#      with GEN_MISRA_REPORT=1 (make misra-gen-report) also its MISRA findings counted per rule, for information.
# Fails on any finding, on an inline suppression that suppresses nothing (cppcheck: unmatchedSuppression),
# and on a project-wide entry that no run used.
#
# Inputs (environment): Q_DIR, CPPCHECK, INC, M4_PORT, LINUX_PORT, TARGET_SRCS (core + CAN), M4_SRCS, LINUX_SRCS,
#                       GEN_SRCS, HEADERS, M4_HEADERS, LINUX_HEADERS, PY3, LINUX_REPORT_ONLY (0: gating, the
#                       default), GEN_MISRA_REPORT
set -uo pipefail
: "${Q_DIR:?}" "${CPPCHECK:=cppcheck}" "${PY3:=python3}"
out="$Q_DIR/cppcheck"
rm -rf "$out"
mkdir -p "$out"
common=(--std=c99 --enable=warning,style,performance,portability,information --inline-suppr
        --suppress=missingIncludeSystem --error-exitcode=1 -q
        --template='{file}:{line}:{column}: {severity}: {message} [{id}]')
misra=(--addon=tools/cppcheck-misra.json)
rc=0
pairs=()

# A finding is any located message, except the "unmatched" report of a project-wide (file-list or command-line)
# suppression, which is only stale when no run used it (checked at the end).
findings() { # log, regex of the files whose findings this run reports
    grep -E '^[^ ]+:[0-9-]+:[0-9]+: ' "$1" | grep -vE '^[^ ]+:(-1|0):0: information: Unmatched suppression' \
        | grep -E "^($2)" || true
}

run() { # name platform misra|nomisra report-regex files...
    local name=$1 platform=$2 mode=$3 report=$4
    shift 4
    local files=("$@")
    local supp="$out/$name.supp" log="$out/$name.log"
    mkdir -p "$out/$name"
    local emit=(--emit-suppressions "$supp" --for "${files[@]}" $HEADERS)
    [[ $name == linux ]] && emit+=($LINUX_HEADERS)
    [[ $name == target ]] && emit+=($M4_HEADERS)
    [[ $mode == nomisra ]] && emit+=(--no-misra)
    "$PY3" tools/misra_deviations.py "${emit[@]}" || return 1
    local addon=("${misra[@]}")
    [[ $mode == nomisra ]] && addon=()
    "$CPPCHECK" "${common[@]}" "${addon[@]}" --platform="$platform" $INC -I"$M4_PORT" -I"$LINUX_PORT" \
        --cppcheck-build-dir="$out/$name" --suppressions-list="$supp" "${files[@]}" > "$log" 2>&1
    pairs+=("$supp" "$log")
    local f
    f=$(findings "$log" "$report")
    if [[ -n $f ]]; then
        echo "$f"
        echo "cppcheck ($name): $(echo "$f" | wc -l) finding(s)"
        return 1
    fi
    echo "cppcheck ($name): ${#files[@]} files analysed, clean"
}

read -r -a target <<< "${TARGET_SRCS:-}"
read -r -a m4 <<< "${M4_SRCS:-}"
read -r -a linux <<< "${LINUX_SRCS:-}"
read -r -a gen <<< "${GEN_SRCS:-}"

echo "cppcheck + MISRA C:2012 addon: target program, $((${#target[@]} + ${#m4[@]})) files (arm32)"
run target arm32-wchar_t4 misra "firmware/" "${target[@]}" "${m4[@]}" || rc=1
if ((${#linux[@]})); then
    echo "cppcheck + MISRA C:2012 addon: Linux daemon, ${#linux[@]} port files + the core and CAN code (unix64)"
    if [[ ${LINUX_REPORT_ONLY:-0} == 1 ]]; then
        # Listed, not gating: only on request, while reworking the port (docs/misra.md, "Scope").
        run linux unix64 misra "$LINUX_PORT/" "${target[@]}" "${linux[@]}" \
            || echo "cppcheck (linux): REPORT-ONLY: the findings above do not fail the gate (docs/misra.md, Scope)"
    else
        run linux unix64 misra "$LINUX_PORT/" "${target[@]}" "${linux[@]}" || rc=1
    fi
else
    echo "cppcheck: Linux port SKIPPED: $LINUX_PORT/*.c does not exist yet"
fi
if ((${#gen[@]})); then
    echo "cppcheck (its own checks, no MISRA addon): generated codec ${gen[*]}"
    run gen arm32-wchar_t4 nomisra "firmware/" "${gen[@]}" || rc=1
    if [[ ${GEN_MISRA_REPORT:-0} == 1 ]]; then
        mkdir -p "$out/genmisra"
        "$CPPCHECK" --std=c99 -q "${misra[@]}" --platform=arm32-wchar_t4 $INC --suppress=missingIncludeSystem \
            --cppcheck-build-dir="$out/genmisra" --template='{id}' "${gen[@]}" 2>&1 | grep '^misra-' | sort \
            | uniq -c | sort -rn | awk '{s = s " " substr($2, 13) " x" $1; n += $1}
                END {print "generated codec: " n + 0 " MISRA findings, for information only (not gating):" s}'
    fi
fi
"$PY3" tools/misra_deviations.py --stale "${pairs[@]}" || rc=1
if ((rc == 0)); then echo "cppcheck: clean"; else echo "cppcheck: FINDINGS above (file:line:col: severity: message [id])"; fi
exit $rc
