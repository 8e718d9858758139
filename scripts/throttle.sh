#!/usr/bin/env bash
# throttle.sh FACTOR -- COMMAND...
#
# Runs COMMAND (and every process it starts) on a machine made about FACTOR times slower: a
# uniquely named child cgroup gets a CPU quota of nproc/FACTOR cores (cgroup v2 cpu.max where the
# cpu controller is available, else cgroup v1 CFS quota), the command runs inside it, and a fixed
# CPU workload timed outside and inside the cgroup says the slowdown actually obtained. Lines of its
# own go to stderr, prefixed "[throttle]". It exits with the command's exit status.
#
# It never runs the command unthrottled and reports success: where it cannot make the slowdown
# (no usable cgroup, no permission, a measured slowdown below half of FACTOR) it says why and
# exits 3 without running the command. Usage errors exit 2. FACTOR 1 runs the command unthrottled.
#
#   bash scripts/throttle.sh 4 -- make test
set -euo pipefail

# The CFS period: the quota is handed out per period, and a cgroup that has spent its quota is
# stalled until the period ends. A short period (10 ms instead of the kernel's default 100 ms)
# keeps each stall short (at most 10 ms), so the command runs slower evenly instead of in bursts
# of 100 ms stalls that would look like hangs to timing-sensitive code (timeouts, rate loops).
readonly PERIOD_US=10000
readonly QUOTA_MIN_US=1000     # the kernel refuses a quota below 1 ms (cpu.max and cfs_quota_us)
readonly PERIOD_MAX_US=1000000 # nor a period above 1 s
readonly LEFTOVER_GRACE_S=2     # what the command left running may exit on its own this long
# the fixed workload: each worker's unthrottled time aims at this many seconds (see calibrate)
readonly WORK_TARGET_US=300000

say() { printf '[throttle] %s\n' "$*" >&2; }

usage() {
    cat >&2 <<'EOF'
usage: throttle.sh FACTOR -- COMMAND [ARG...]
  Runs COMMAND on a machine made about FACTOR times slower (a CPU quota of nproc/FACTOR cores
  in a cgroup that COMMAND and all its children run in), prints the measured slowdown to stderr
  and exits with COMMAND's exit status. FACTOR is a number >= 1 (1: run unthrottled).
  Exit status 2: usage error; 3: cannot throttle (the command is then not run).
EOF
}

usage_error() {
    say "usage error: $*"
    usage
    exit 2
}

cannot_throttle() {
    local reason
    for reason in "$@"; do say "cannot throttle: $reason"; done
    say "not running the command (it would run unthrottled); exit status 3"
    exit 3
}

# Microseconds since the epoch, into the global NOW (no fork where bash has EPOCHREALTIME;
# the digits only, whatever the locale's decimal separator).
NOW=0
now_us() {
    if [ -n "${EPOCHREALTIME:-}" ]; then
        NOW=${EPOCHREALTIME//[!0-9]/}
    else
        NOW=$(($(date +%s%N) / 1000))
    fi
}

fmt_s() { # microseconds -> seconds with two decimals
    printf '%d.%02d' $(($1 / 1000000)) $((($1 % 1000000) / 10000))
}

# ---------------------------------------------------------------------------------------- args
if [ $# -ge 1 ] && { [ "$1" = -h ] || [ "$1" = --help ]; }; then
    usage
    exit 0
fi
[ $# -ge 1 ] || usage_error "missing FACTOR (and '--' and COMMAND)"
[ "$1" != -- ] || usage_error "missing FACTOR before '--'"
FACTOR=$1
shift
[[ $FACTOR =~ ^[0-9]+([.][0-9]+)?$ ]] || usage_error "FACTOR '$FACTOR' is not a number >= 1 (e.g. 4 or 2.5)"
awk -v f="$FACTOR" 'BEGIN { exit !(f >= 1) }' ||
    usage_error "FACTOR $FACTOR is below 1 (the slowdown must be a number >= 1)"
[ $# -ge 1 ] || usage_error "missing '--' after FACTOR $FACTOR (and no COMMAND)"
[ "$1" = -- ] || usage_error "missing '--' between FACTOR and COMMAND (got '$1')"
shift
[ $# -ge 1 ] || usage_error "no COMMAND after '--'"

NPROC=$(nproc)
CG=           # the cgroup directory once made
CG_VERSION=   # v1 or v2
CMD_PID=      # the command, once started
CMD_DONE=     # set once the command has exited
GOT_SIGNAL=0  # a trap ran (wait was interrupted)
ENTER_FAILED= # the command's subshell could not enter the cgroup

# ------------------------------------------------------------------------------------- cleanup
# pids in the cgroup, one per line (empty when none)
cgroup_pids() {
    if [ -r "$CG/cgroup.procs" ]; then cat "$CG/cgroup.procs" 2>/dev/null || true; fi
}

in_cgroup() { # in_cgroup PID: is PID in the cgroup
    local p
    while read -r p; do [ "$p" = "$1" ] && return 0; done <"$CG/cgroup.procs"
    return 1
}

# Removes the cgroup. Processes still in it then are the command's own descendants (or the
# measurement's workers) left behind: they are killed, but only once the command has exited.
cleanup() {
    [ -n "$CG" ] && [ -d "$CG" ] || return 0
    if [ -n "$CMD_PID" ] && [ -z "$CMD_DONE" ]; then
        say "warning: exiting while the command (pid $CMD_PID) still runs; leaving $CG in place"
        return 0
    fi
    local pids tries=0 said= wait
    # what exits on its own once the command has (multiprocessing's resource tracker, say) is
    # given LEFTOVER_GRACE_S first: only what is still there then is the command's leftover
    for ((wait = 0; wait < LEFTOVER_GRACE_S * 10; wait++)); do
        [ -n "$(cgroup_pids)" ] || break
        sleep 0.1
    done
    while :; do
        pids=$(cgroup_pids)
        [ -n "$pids" ] || break
        if [ -z "$said" ]; then
            say "killing what the command left running in the cgroup: pids $(echo "$pids" | tr '\n' ' ')"
            said=1
        fi
        # SIGTERM first, SIGKILL after 1 s; give up after 5 s
        # shellcheck disable=SC2086 # the pids are to be split
        if [ "$tries" -lt 10 ]; then kill -TERM $pids 2>/dev/null || true; else kill -KILL $pids 2>/dev/null || true; fi
        tries=$((tries + 1))
        if [ "$tries" -gt 50 ]; then
            say "warning: processes still in $CG after 5 s: $(echo "$pids" | tr '\n' ' '); leaving it"
            return 0
        fi
        sleep 0.1
    done
    # an exited process may take a moment to leave the cgroup's accounting
    for tries in 1 2 3 4 5 6 7 8 9 10; do
        rmdir "$CG" 2>/dev/null && break
        sleep 0.1
    done
    if [ -d "$CG" ]; then
        say "warning: could not remove $CG"
    fi
    CG=
}
trap cleanup EXIT
# before the command runs, a signal ends the script (cleanup then removes the cgroup)
trap 'exit 129' HUP
trap 'exit 130' INT
trap 'exit 143' TERM

# ------------------------------------------------------------------------- run, with forwarding
# Is this script in the terminal's foreground process group? Then a SIGINT it got most likely
# came from the terminal (Ctrl-C), which delivered it to the command too: it is in the same group.
# shellcheck disable=SC2317 # called from the traps below
tty_foreground() {
    local stat rest pgrp tpgid
    stat=$(</proc/$$/stat) || return 1
    rest=${stat##*) } # the fields after "(comm)": state ppid pgrp session tty_nr tpgid ...
    read -r _ _ pgrp _ _ tpgid _ <<<"$rest"
    [ "$tpgid" -gt 0 ] && [ "$pgrp" = "$tpgid" ]
}

# shellcheck disable=SC2317 # called from traps
forward() {
    GOT_SIGNAL=1
    [ -n "$CMD_PID" ] && [ -z "$CMD_DONE" ] || return 0
    if [ "$1" = INT ] && tty_foreground; then
        return 0 # the terminal's SIGINT reached the command already; one is enough
    fi
    say "forwarding SIG$1 to the command (pid $CMD_PID)"
    kill -s "$1" "$CMD_PID" 2>/dev/null || true
}

# The command's subshell: enter the cgroup (when there is one), check that it did, and only then
# exec the command, so that it and every process it starts run throttled.
run_inside() {
    trap - HUP INT QUIT TERM USR1 EXIT
    if [ -n "$CG" ]; then
        if ! { printf '%s\n' "$BASHPID" >"$CG/cgroup.procs"; } 2>/dev/null || ! in_cgroup "$BASHPID"; then
            say "cannot throttle: could not move the command's process into $CG"
            kill -USR1 $$ 2>/dev/null || true
            exit 3
        fi
    fi
    exec "$@"
}

run_command() {
    local start rc
    trap 'forward HUP' HUP
    trap 'forward INT' INT
    trap 'forward TERM' TERM
    trap 'GOT_SIGNAL=1; ENTER_FAILED=1' USR1
    now_us
    start=$NOW
    # an asynchronous command's stdin is /dev/null unless redirected: keep the script's own
    if { : <&0; } 2>/dev/null; then
        run_inside "$@" <&0 &
    else
        run_inside "$@" &
    fi
    CMD_PID=$!
    while :; do
        GOT_SIGNAL=0
        rc=0
        wait "$CMD_PID" || rc=$?
        # wait returned for the command's exit, not for a trap
        [ "$GOT_SIGNAL" = 1 ] || break
        # a trap interrupted wait: bash keeps the status of an exited child for the next wait
        kill -0 "$CMD_PID" 2>/dev/null || { rc=0; wait "$CMD_PID" || rc=$?; break; }
    done
    CMD_DONE=1
    now_us
    if [ -n "$ENTER_FAILED" ]; then
        cleanup
        cannot_throttle "the command's process could not enter the cgroup (it was not run)"
    fi
    cleanup
    say "command exit status $rc; wall time $(fmt_s $((NOW - start))) s"
    exit "$rc"
}

if awk -v f="$FACTOR" 'BEGIN { exit !(f == 1) }'; then
    say "FACTOR 1: running the command unthrottled (no cgroup, no measurement)"
    run_command "$@"
fi

# ------------------------------------------------------------------------------ quota, period
# Total quota = nproc * period / FACTOR, so that the whole machine's throughput is FACTOR times
# less. Where that is below the kernel's 1 ms minimum, the period grows instead.
read -r PERIOD QUOTA < <(awk -v n="$NPROC" -v f="$FACTOR" -v p="$PERIOD_US" -v qmin="$QUOTA_MIN_US" \
    'BEGIN { q = n * p / f; if (q < qmin) { p = qmin * f / n; q = qmin }
             printf "%d %d\n", p + 0.5, q + 0.5 }')
if [ "$PERIOD" -gt "$PERIOD_MAX_US" ]; then
    cannot_throttle "FACTOR $FACTOR on $NPROC cores needs a quota below the kernel's minimum (${QUOTA_MIN_US}us per period of at most ${PERIOD_MAX_US}us); the largest FACTOR here is $((NPROC * PERIOD_MAX_US / QUOTA_MIN_US))"
fi
CORES=$(awk -v q="$QUOTA" -v p="$PERIOD" 'BEGIN { printf "%.2f", q / p }')

# -------------------------------------------------------------------------------- the cgroup
REASONS=()

make_cgroup_dir() { # make_cgroup_dir PARENT: a new uniquely named child, into CG
    local parent=$1 i name err
    for i in '' -1 -2 -3 -4 -5 -6 -7 -8 -9; do
        name=tac-throttle-$$$i
        if err=$(mkdir "$parent/$name" 2>&1); then
            CG=$parent/$name
            return 0
        fi
        [ -e "$parent/$name" ] || break # not "exists": permission or the like
    done
    REASONS+=("cannot make a cgroup under $parent: ${err#mkdir: }")
    return 1
}

write_file() { # write_file FILE VALUE: the error message, if any, into WRITE_ERR
    WRITE_ERR=$({ printf '%s\n' "$2" >"$1"; } 2>&1) && return 0
    WRITE_ERR=${WRITE_ERR##*: }
    return 1
}

try_v2() { # try_v2 ROOT
    local root=$1 controllers
    controllers=$(cat "$root/cgroup.controllers" 2>/dev/null) || {
        REASONS+=("cgroup v2 at $root: cannot read cgroup.controllers")
        return 1
    }
    if ! [[ " $controllers " == *" cpu "* ]]; then
        REASONS+=("cgroup v2 at $root: no cpu controller (its controllers: ${controllers:-none})")
        return 1
    fi
    if ! [[ " $(cat "$root/cgroup.subtree_control" 2>/dev/null) " == *" cpu "* ]]; then
        # needed for a child to get cpu.max; left enabled (other cgroups may come to rely on it)
        if ! write_file "$root/cgroup.subtree_control" +cpu; then
            REASONS+=("cgroup v2 at $root: cannot enable the cpu controller in cgroup.subtree_control ($WRITE_ERR)")
            return 1
        fi
        say "enabled the cpu controller in $root/cgroup.subtree_control (left enabled)"
    fi
    make_cgroup_dir "$root" || return 1
    if ! write_file "$CG/cpu.max" "$QUOTA $PERIOD"; then
        REASONS+=("cgroup v2 at $root: cannot set $CG/cpu.max ($WRITE_ERR)")
        rmdir "$CG" 2>/dev/null || true
        CG=
        return 1
    fi
    CG_VERSION=v2
}

try_v1() { # try_v1 MOUNTPOINT (of a hierarchy with the cpu controller)
    local root=$1
    if [ ! -e "$root/cpu.cfs_quota_us" ]; then
        REASONS+=("cgroup v1 at $root: no cpu.cfs_quota_us (kernel without CFS bandwidth control)")
        return 1
    fi
    make_cgroup_dir "$root" || return 1
    if ! write_file "$CG/cpu.cfs_period_us" "$PERIOD" || ! write_file "$CG/cpu.cfs_quota_us" "$QUOTA"; then
        REASONS+=("cgroup v1 at $root: cannot set the CFS quota in $CG ($WRITE_ERR)")
        rmdir "$CG" 2>/dev/null || true
        CG=
        return 1
    fi
    CG_VERSION=v1
}

setup_cgroup() {
    local root
    if [ ! -r /proc/mounts ]; then
        REASONS+=("no /proc/mounts to find cgroups in")
        return 1
    fi
    # cgroup v2 first: its roots (/sys/fs/cgroup, or /sys/fs/cgroup/unified on hybrid systems)
    while read -r root; do
        try_v2 "$root" && return 0
    done < <(awk '$3 == "cgroup2" { print $2 }' /proc/mounts)
    # then a cgroup v1 hierarchy with the cpu controller (/sys/fs/cgroup/cpu, .../cpu,cpuacct)
    while read -r root; do
        try_v1 "$root" && return 0
    done < <(awk '$3 == "cgroup" { n = split($4, o, ","); for (i = 1; i <= n; i++) if (o[i] == "cpu") print $2 }' /proc/mounts)
    [ ${#REASONS[@]} -gt 0 ] || REASONS+=("no cgroup v2 nor v1 cpu hierarchy is mounted")
    return 1
}

if [ "$(id -u)" != 0 ]; then
    REASONS+=("not root (uid $(id -u)): making a cgroup and moving processes into it needs root")
fi
if ! setup_cgroup; then
    cannot_throttle "${REASONS[@]}"
fi
say "cgroup $CG_VERSION $CG: quota ${QUOTA}us per ${PERIOD}us period = $CORES of $NPROC cores"

# ------------------------------------------------------------------------ measure the slowdown
# The fixed workload: each worker hashes BYTES zero bytes (sha256sum, in coreutils everywhere:
# CPU-bound, no disk). BYTES is calibrated once, unthrottled, so that a worker takes about
# WORK_TARGET_US, less for a large FACTOR so that the throttled run stays near 1.2 s.
burn() { head -c "$BYTES" /dev/zero | sha256sum >/dev/null; }
burn_workers() {
    local i
    for ((i = 0; i < $1; i++)); do burn & done
    wait
}

# timed_workers N inside|outside: the workload with N parallel workers, outside the cgroup or
# inside it; its wall time into ELAPSED and the CPU time its processes used into CPU (both in
# microseconds; the CPU time from bash's `times`: user + system of the waited-for children).
ELAPSED=0
CPU=0
timed_workers() {
    local t0 rc=0 out
    now_us
    t0=$NOW
    out=$(
        if [ "$2" = inside ]; then
            if ! { printf '%s\n' "$BASHPID" >"$CG/cgroup.procs"; } 2>/dev/null || ! in_cgroup "$BASHPID"; then
                exit 97
            fi
        fi
        burn_workers "$1"
        times
    ) || rc=$?
    now_us
    [ "$rc" != 97 ] || cannot_throttle "could not move the measurement's process into $CG"
    [ "$rc" = 0 ] || cannot_throttle "the measurement's workload failed $2 the cgroup (status $rc)"
    ELAPSED=$((NOW - t0))
    # the last line of `times` is the children's "XmY.YYYs XmY.YYYs" (user, system)
    CPU=$(printf '%s\n' "$out" | awk 'END { t = 0; for (i = 1; i <= 2; i++) { split($i, a, /[ms]/); t += a[1] * 60 + a[2] }
                                            printf "%d", t * 1000000 }')
}

calibrate() {
    local target
    target=$(awk -v t="$WORK_TARGET_US" -v f="$FACTOR" \
        'BEGIN { x = 1200000 / f; if (x > t) x = t; if (x < 100000) x = 100000; printf "%d", x }')
    BYTES=$((32 * 1024 * 1024))
    timed_workers 1 outside
    [ "$ELAPSED" -gt 0 ] || ELAPSED=1
    BYTES=$(awk -v b="$BYTES" -v t="$target" -v e="$ELAPSED" 'BEGIN { printf "%d", b * t / e }')
    [ "$BYTES" -ge 1048576 ] || BYTES=1048576
}

calibrate
timed_workers "$NPROC" outside
PAR_OUT=$ELAPSED
CPU_OUT=$CPU
timed_workers "$NPROC" inside
PAR_IN=$ELAPSED
CPU_IN=$CPU
timed_workers 1 outside
ONE_OUT=$ELAPSED
timed_workers 1 inside
ONE_IN=$ELAPSED

# RATIO: the parallel workload's wall-time slowdown (the figure asked for); ONE_RATIO: the single
# worker's; USED_OUT/USED_IN: the cores the parallel workload got unthrottled/throttled (CPU
# time / wall time). VERDICT: ok (RATIO >= FACTOR/2); busy (RATIO below that, but the throttled run
# got at most 1.5 x its quota while the unthrottled one got more than that: the quota is in
# force and other load on the machine slowed the unthrottled run, which lowers RATIO); low.
read -r RATIO ONE_RATIO USED_OUT USED_IN VERDICT < <(awk -v a="$PAR_OUT" -v b="$PAR_IN" -v c="$ONE_OUT" \
    -v d="$ONE_IN" -v co="$CPU_OUT" -v ci="$CPU_IN" -v f="$FACTOR" -v q="$CORES" '
    function div(x, y) { return x / (y > 0 ? y : 1) }
    BEGIN {
        r = div(b, a); s = div(d, c); uo = div(co, a); ui = div(ci, b)
        v = (r >= 0.5 * f) ? "ok" : (ui <= 1.5 * q && uo > 1.5 * q) ? "busy" : "low"
        printf "%.2f %.2f %.2f %.2f %s\n", r, s, uo, ui, v
    }')
ONE_CORES=$(awk -v c="$CORES" 'BEGIN { printf "%.2f", (c < 1 ? c : 1) }')

say "cgroup $CG_VERSION quota=${QUOTA}us/period=${PERIOD}us ($CORES of $NPROC cores); fixed workload" \
    "($NPROC workers): $(fmt_s "$PAR_OUT") s unthrottled, $(fmt_s "$PAR_IN") s throttled: slowdown x$RATIO (asked x$FACTOR)"
say "single worker: $(fmt_s "$ONE_OUT") s unthrottled, $(fmt_s "$ONE_IN") s throttled: slowdown x$ONE_RATIO" \
    "(one thread can use at most $ONE_CORES of a core here)"
say "cores the workload got: $USED_OUT of $NPROC unthrottled, $USED_IN throttled (quota $CORES)"
case $VERDICT in
ok) ;;
busy)
    say "warning: the slowdown x$RATIO is below half of x$FACTOR because other load on the machine" \
        "slowed the unthrottled run (it got $USED_OUT of $NPROC cores); the quota is in force" \
        "(the throttled run got $USED_IN cores)"
    ;;
*)
    cannot_throttle "the measured slowdown x$RATIO is below half of the asked x$FACTOR (the throttled workload got $USED_IN cores against a quota of $CORES, unthrottled $USED_OUT of $NPROC: $(
        awk -v i="$USED_IN" -v q="$CORES" 'BEGIN { print (i > 1.5 * q) ? "the quota is not in force" : "the machine is too busy to show the quota in force" }'))"
    ;;
esac

run_command "$@"
