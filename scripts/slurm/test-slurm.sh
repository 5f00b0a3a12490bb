#!/usr/bin/env bash
# End-to-end test of the cluster scripts (issue 24). Simulates three short flights over the
# same ground (one world, three plans, three GPS seeds), then
#   - runs the pipeline locally (scripts/slurm/run-local.sh: flights, N parallel tile ranges,
#     finish), checks the region (tiles, VRT, COG) and that a second run redoes nothing;
#   - unless --local-only: starts a one-node Slurm cluster on localhost (munged, slurmctld and
#     slurmd, all started here with their own key, config, ports and spool under a temporary
#     folder, stopped at the end), submits the same pipeline with scripts/slurm/submit.sh
#     (flight array → dependent merge array → finish) and checks that every merged tile is
#     byte for byte what the same merge gives run locally on the cluster's sessions.
# Skips (exit 77, ctest's SKIP_RETURN_CODE) with a message when Slurm or munge are absent.
#
#   scripts/slurm/test-slurm.sh [--local-only] [WORKDIR]
#   ORTHOFUSE_BIN=build/app/orthofuse scripts/slurm/test-slurm.sh
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
LOCAL_ONLY=0
if [[ "${1:-}" == "--local-only" ]]; then LOCAL_ONLY=1; shift; fi
export ORTHOFUSE_BIN="$(realpath "${ORTHOFUSE_BIN:-$ROOT/build/app/orthofuse}")"
[[ -x "$ORTHOFUSE_BIN" ]] || { echo "test-slurm: no orthofuse binary at $ORTHOFUSE_BIN (build it, or set ORTHOFUSE_BIN)" >&2; exit 2; }
if (( ! LOCAL_ONLY )); then
  for tool in munged slurmctld slurmd sbatch squeue sinfo; do
    if ! command -v "$tool" > /dev/null; then
      echo "test-slurm: SKIPPED: '$tool' is not installed (Debian: apt-get install slurm-wlm munge, see scripts/install-deps.sh)"
      exit 77
    fi
  done
fi
WORK="${1:-$(mktemp -d /tmp/orthofuse-slurm.XXXXXX)}"
mkdir -p "$WORK"
WORK="$(realpath "$WORK")"
echo "test-slurm: working in $WORK"
fail() { echo "test-slurm: FAILED: $*" >&2; exit 1; }

# Three short flights over one world: the same texture (world.half_extent_m fixes it), three
# lawnmower headings, three seeds (GPS noise and bias walk); small frames (the simulator's
# camera at half size) to keep the test short.
cat > "$WORK/camera_480x270.yaml" <<'CAM'
name: simulated 480x270 video camera (test-slurm.sh)
model: brown_conrady
width: 480
height: 270
fx: 350.0
fy: 350.0
cx: 239.5
cy: 134.5
distortion: [-0.06, 0.015, 0.0002, -0.0001, 0.0]
CAM
SIM=(--set camera.profile="$WORK/camera_480x270.yaml" --set flight.duration_s=20 --set flight.lane_length_m=60 --set flight.lane_spacing_m=40 --set flight.fps=5
     --set world.half_extent_m=200 --set gps.formats=[csv] --set camera.noise_sigma=1.0)
flights="$WORK/flights.txt"
slurm_flights="$WORK/flights-slurm.txt"
: > "$flights"
: > "$slurm_flights"
heading=(0 60 120)
for i in 0 1 2; do
  f="$WORK/flight$i"
  if [[ ! -f "$f/truth/scenario.yaml" ]]; then
    "$ORTHOFUSE_BIN" simulate --out "$f" --force "${SIM[@]}" --set seed=$((i + 1)) \
      --set flight.track_heading_deg="${heading[$i]}" > "$WORK/simulate$i.log" 2>&1 || fail "simulate $i (see $WORK/simulate$i.log)"
  fi
  echo "$f $WORK/local/session$i" >> "$flights"
  echo "$f $WORK/slurm/session$i" >> "$slurm_flights"
done
export RUN_ARGS="--deterministic"
N=3

# The local pipeline.
mkdir -p "$WORK/local"
bash "$HERE/run-local.sh" "$flights" "$WORK/local/region" "$N" || fail "run-local.sh"
region="$WORK/local/region"
[[ -f "$region/mosaic.tif" && -f "$region/mosaic.vrt" && -f "$region/region.json" ]] || fail "no mosaic.tif/mosaic.vrt/region.json in $region"
tiles=$(find "$region/tiles" -name '*.tif' | wc -l)
(( tiles > 0 )) || fail "no merged tile in $region/tiles"
for i in 0 1 2; do
  [[ -f "$WORK/local/session$i/registration.json" ]] || fail "session$i has no registration.json"
done
grep -h "merge: range" "$region"/logs/merge-*.out
# Idempotent: a second pass writes no tile and does not redo the finish.
bash "$HERE/run-local.sh" "$flights" "$region" "$N" > /dev/null || fail "second run-local.sh"
if grep -h "merge: range" "$region"/logs/merge-*.out | grep -v " 0 written" > /dev/null; then
  fail "the second pass merged tiles again: $(grep -h 'merge: range' "$region"/logs/merge-*.out)"
fi
grep -q "already current" "$region/logs/finish.out" || fail "the second finish wrote the COG again"
echo "test-slurm: local pipeline OK ($tiles tiles)"
if (( LOCAL_ONLY )); then exit 0; fi

# A one-node cluster on localhost.
C="$WORK/cluster"
rm -rf "$C" && mkdir -p "$C"/{state,spool,munge}
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2> /dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2> /dev/null || true; done
}
trap cleanup EXIT
dd if=/dev/urandom of="$C/munge/munge.key" bs=1024 count=1 status=none
chmod 711 "$C/munge"
chmod 400 "$C/munge/munge.key"
munged --foreground --force --key-file="$C/munge/munge.key" --socket="$C/munge/munge.sock" \
  --pid-file="$C/munge/munged.pid" --log-file="$C/munge/munged.log" --seed-file="$C/munge/munge.seed" \
  > "$C/munge/munged.out" 2>&1 &
pids+=($!)
host=$(hostname -s)
port=$((17000 + RANDOM % 2000))
user=$(id -un)
cat > "$C/slurm.conf" <<CONF
ClusterName=orthofuse-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$C/munge/munge.sock
StateSaveLocation=$C/state
SlurmdSpoolDir=$C/spool
SlurmctldPidFile=$C/slurmctld.pid
SlurmdPidFile=$C/slurmd.pid
SlurmctldLogFile=$C/slurmctld.log
SlurmdLogFile=$C/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
SlurmdTimeout=60
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$C/slurm.conf"
for _ in $(seq 50); do [[ -S "$C/munge/munge.sock" ]] && break; sleep 0.1; done
slurmctld -D -i -f "$SLURM_CONF" > "$C/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" > "$C/slurmd.out" 2>&1 &
pids+=($!)
ready=0
for _ in $(seq 60); do
  if sinfo -h -o %t 2> /dev/null | grep -qE '^(idle|mix|alloc)'; then ready=1; break; fi
  sleep 1
done
(( ready )) || fail "the cluster did not come up in 60 s (see $C/slurmctld.log, $C/slurmd.log)"
echo "test-slurm: cluster up on $host:$port"

mkdir -p "$WORK/slurm"
jobs=$(bash "$HERE/submit.sh" "$slurm_flights" "$WORK/slurm/region" "$N") || fail "submit.sh"
echo "test-slurm: submitted $jobs"
done_ok=0
for _ in $(seq 900); do
  if [[ -z "$(squeue -h 2> /dev/null)" ]]; then done_ok=1; break; fi
  if squeue -h -o %r 2> /dev/null | grep -q DependencyNeverSatisfied; then
    fail "a step failed, its dependants never start: $(squeue -h -o '%i %j %r'); logs in $WORK/slurm/region/logs"
  fi
  sleep 1
done
(( done_ok )) || fail "jobs still queued after 900 s: $(squeue)"
sregion="$WORK/slurm/region"
[[ -f "$sregion/mosaic.tif" ]] || fail "no $sregion/mosaic.tif (logs in $sregion/logs: $(ls "$sregion/logs"))"
for i in 0 1 2; do
  [[ -f "$WORK/slurm/session$i/.orthofuse-done" && -f "$WORK/slurm/session$i/mosaic.vrt" ]] ||
    fail "the flight task $i did not finish its session (logs in $sregion/logs)"
done
# The same merge run locally, in one process, on the sessions the cluster made (`run` itself
# is not bit-reproducible between processes, so the local sessions above may differ in the
# last bits): every tile byte for byte the cluster's.
check="$WORK/slurm-check"
rm -rf "$check"
"$ORTHOFUSE_BIN" merge "$WORK"/slurm/session{0,1,2} --out "$check" > "$WORK/slurm-check.log" 2>&1 ||
  fail "local merge of the cluster's sessions (see $WORK/slurm-check.log)"
(cd "$check/tiles" && find . -name '*.tif' | sort) > "$WORK/local-tiles.txt"
(cd "$sregion/tiles" && find . -name '*.tif' | sort) > "$WORK/slurm-tiles.txt"
cmp -s "$WORK/local-tiles.txt" "$WORK/slurm-tiles.txt" || fail "the tile sets differ (diff $WORK/local-tiles.txt $WORK/slurm-tiles.txt)"
while read -r t; do
  cmp -s "$check/tiles/$t" "$sregion/tiles/$t" || fail "tile $t differs between the local and the Slurm merge"
done < "$WORK/local-tiles.txt"
echo "test-slurm: Slurm pipeline OK: $(wc -l < "$WORK/local-tiles.txt") tiles identical to the same merge run locally"
