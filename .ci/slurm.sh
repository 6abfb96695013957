#!/usr/bin/env bash
# A one-node SLURM cluster on this machine, for the SLURM profile test
# (tests/e2e/test_slurm.py).  Debian 12 (SLURM 22.05), run as root, no systemd.
#
#   bash .ci/slurm.sh up     install slurm-wlm + munge if missing, start munged,
#                            slurmctld and slurmd, wait until the node is idle
#   bash .ci/slurm.sh down   stop exactly the daemons that `up` started
#
# No accounting (no slurmdbd): the Snakemake SLURM plugin is told to query job
# status with `squeue` (profiles/slurm: slurm-status-command), which sees
# finished jobs for MinJobAge seconds, so MinJobAge is set well above the
# plugin's status-check interval.
#
# Everything the cluster writes lives in $STATE (default /var/tmp/phasemod-slurm):
# pid files, spool dirs, daemon logs, and `started.pids`, the daemons this
# script started ("name pid" per line), which is all that `down` stops.  The
# one file outside it is /etc/slurm/slurm.conf (where sinfo/sbatch look for
# it); it carries a marker line, and a slurm.conf without the marker (somebody
# else's cluster) is never overwritten or removed.
set -euo pipefail

STATE=${PHASEMOD_SLURM_STATE:-/var/tmp/phasemod-slurm}
CONF=/etc/slurm/slurm.conf
MARKER="# written by phasemod .ci/slurm.sh"
PIDS=$STATE/started.pids
PARTITION=debug

log() { echo "slurm.sh: $*" >&2; }
die() { log "error: $*"; exit 1; }

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

alive() { # alive PID NAME: is PID running (not a zombie) and is its command NAME?
    [[ $1 =~ ^[0-9]+$ && -r /proc/$1/stat ]] || return 1
    local stat
    stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 1
    [[ $stat == "$1 ($2) "* && $stat != "$1 ($2) Z"* ]]
}

record() { # record NAME PIDFILE: wait for a daemon's pid file, note the pid
    local name=$1 file=$2 pid=""
    for _ in $(seq 100); do # the forked daemon writes its pid file a moment later
        pid=$(cat "$file" 2>/dev/null || true)
        alive "$pid" "$name" && break
        sleep 0.1
    done
    alive "$pid" "$name" || die "$name did not start (no live pid in $file); see $STATE/log/"
    echo "$name $pid" >>"$PIDS"
}

install_packages() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null &&
        command -v sinfo >/dev/null && command -v munged >/dev/null; then
        log "slurm-wlm and munge already installed"
        return
    fi
    [[ $(id -u) == 0 ]] || die "installing slurm-wlm and munge needs root (apt-get)"
    local t0
    t0=$(now)
    log "installing slurm-wlm and munge with apt-get"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
    log "apt-get update + install took $(elapsed "$t0") s"
}

start_munge() {
    # A munged that is already running (the system's) is used, not restarted.
    if munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1; then
        log "munged already answers; using it"
        return
    fi
    if [[ ! -s /etc/munge/munge.key ]]; then
        log "creating /etc/munge/munge.key"
        install -d -m 0700 -o munge -g munge /etc/munge
        dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
        chown munge:munge /etc/munge/munge.key
        chmod 0400 /etc/munge/munge.key
    fi
    install -d -m 0755 -o munge -g munge /run/munge
    install -d -m 0700 -o munge -g munge /var/log/munge /var/lib/munge
    # --force: take over a stale socket left by a munged that was killed.
    runuser -u munge -- munged --force --pid-file=/run/munge/munged.pid
    record munged /run/munge/munged.pid
    munge -n </dev/null | unmunge >/dev/null || die "munged does not answer; see /var/log/munge/munged.log"
    log "started munged"
}

write_conf() {
    if [[ -e $CONF ]] && ! grep -qxF "$MARKER" "$CONF"; then
        die "$CONF exists and was not written by this script; not touching another cluster's configuration"
    fi
    local host cpus mem_mb margin_mb
    host=$(hostname -s)
    cpus=$(nproc)
    mem_mb=$(awk '/^MemTotal:/ { print int($2 / 1024) }' /proc/meminfo)
    # Leave room for the OS and the daemons; slurmd drains a node whose real
    # memory is below RealMemory.
    margin_mb=$((mem_mb / 10 > 512 ? mem_mb / 10 : 512))
    install -d -m 0755 /etc/slurm
    cat >"$CONF" <<EOF
$MARKER
# on $(date -u +%Y-%m-%dT%H:%M:%SZ) for a one-node test cluster; '.ci/slurm.sh down' removes it
ClusterName=phasemod-ci
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
# No cgroups and no systemd here: track processes by parent pid.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/affinity
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
DefMemPerCPU=1000
SchedulerType=sched/backfill
ReturnToService=2
# No accounting (no slurmdbd): job status comes from squeue, which shows a
# finished job for MinJobAge seconds.
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MinJobAge=600
StateSaveLocation=$STATE/spool/slurmctld
SlurmdSpoolDir=$STATE/spool/slurmd
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$STATE/log/slurmctld.log
SlurmdLogFile=$STATE/log/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$((mem_mb - margin_mb)) State=UNKNOWN
PartitionName=$PARTITION Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
    log "wrote $CONF: node $host, $cpus CPUs, RealMemory $((mem_mb - margin_mb)) MB, partition $PARTITION"
}

wait_idle() {
    local t0=$SECONDS state
    while ((SECONDS - t0 < 60)); do
        state=$(sinfo -h -N -p "$PARTITION" -o %t 2>/dev/null | head -n 1 || true)
        [[ $state == idle ]] && return 0
        sleep 1
    done
    die "node not idle after 60 s (sinfo state '${state:-none}'); see $STATE/log/"
}

up() {
    [[ $(id -u) == 0 ]] || die "run as root: the daemons run as root on this one-node test cluster"
    if [[ -s $PIDS ]]; then
        local name pid all=1
        while read -r name pid; do alive "$pid" "$name" || all=0; done <"$PIDS"
        if ((all)) && sinfo -h >/dev/null 2>&1; then
            log "already up (pids in $PIDS)"
            wait_idle
            return
        fi
        log "stale state from an earlier run; stopping what is left of it"
        down
    fi
    install_packages
    local t0
    t0=$(now)
    # A fresh cluster each time: no job or node state from an earlier run.
    rm -rf "$STATE/spool"
    install -d -m 0755 "$STATE/spool/slurmctld" "$STATE/spool/slurmd" "$STATE/log"
    : >"$PIDS"
    start_munge
    write_conf
    slurmctld
    record slurmctld "$STATE/slurmctld.pid"
    slurmd
    record slurmd "$STATE/slurmd.pid"
    wait_idle
    log "cluster up in $(elapsed "$t0") s (started: $(tr '\n' ' ' <"$PIDS"))"
    sinfo >&2
}

down() {
    if [[ ! -s $PIDS ]]; then
        log "nothing to stop ($PIDS is missing or empty)"
    else
        # Jobs still on this cluster would leave slurmstepd processes behind.
        if command -v scancel >/dev/null && sinfo -h >/dev/null 2>&1; then
            scancel --full --quiet --partition "$PARTITION" 2>/dev/null || true
            for _ in $(seq 20); do
                [[ -z $(squeue -h -p "$PARTITION" -t RUNNING,COMPLETING 2>/dev/null) ]] && break
                sleep 0.5
            done
        fi
        local name pid
        # Reverse order: slurmd, slurmctld, then munged, which they talk to.
        tac "$PIDS" | while read -r name pid; do
            if ! alive "$pid" "$name"; then
                log "$name (pid $pid) is not running"
                continue
            fi
            kill -TERM "$pid"
            for _ in $(seq 50); do alive "$pid" "$name" || break; sleep 0.2; done
            if alive "$pid" "$name"; then
                log "$name (pid $pid) ignored SIGTERM for 10 s; sending SIGKILL"
                kill -KILL "$pid"
            fi
            log "stopped $name (pid $pid)"
        done
        rm -f "$PIDS"
    fi
    if [[ -e $CONF ]] && grep -qxF "$MARKER" "$CONF"; then
        rm -f "$CONF"
    fi
}

case ${1:-} in
    up) up ;;
    down) down ;;
    *) echo "usage: bash $0 up|down" >&2; exit 2 ;;
esac
