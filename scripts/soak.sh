#!/usr/bin/env bash
# Soak test of the live daemon (issue 15): a flight bundle looped into one long flight, played by
# `monoalt run --from-bundle` against gpsfake on loopback, in AUTO with the CSV D/A, for MINUTES.
# Every 10 s one row of OUT/soak.csv: resident memory, each camera's frames, drops and latency
# (frame arrival to D/A write, median and p99 of the last 20000 frames, from `monoalt ctl status`),
# the mode, the GPS and the alarms; at the end one summary line on stdout.
# Usage: scripts/soak.sh MINUTES [BUNDLE_DIR] [OUT_DIR]
#   MINUTES     1-600
#   BUNDLE_DIR  a flight bundle (down.mkv, down.csv, gps.nmea; forward.* if any) to loop; default a
#               60 s simulated flight with both cameras, made once in build/soak/lap (about 2 min)
#   OUT_DIR     default build/soak/run-UTC; holds soak.csv, run.log, dac.csv, gpsfake.log
# Environment: BUILD_DIR (default build). Loopback only: gpsfake on 127.0.0.1, the control socket
# and every file in OUT_DIR; the daemon and gpsfake are stopped on exit.
set -euo pipefail
minutes=${1:?usage: scripts/soak.sh MINUTES [BUNDLE_DIR] [OUT_DIR]}
if ! [[ $minutes =~ ^[0-9]+$ ]] || ((minutes < 1 || minutes > 600)); then
  echo "soak.sh: error: MINUTES must be a whole number from 1 to 600, got '$minutes'" >&2
  exit 2
fi
root=$(cd "$(dirname "$0")/.." && pwd)
build=${BUILD_DIR:-$root/build}
monoalt=$build/monoalt
[[ -x $monoalt ]] || { echo "soak.sh: error: $monoalt not built (scripts/build.sh)" >&2; exit 2; }
for p in gpsfake ffmpeg python3; do
  command -v $p > /dev/null || { echo "soak.sh: error: $p not found (scripts/install-deps.sh)" >&2; exit 2; }
done
lap=${2:-}
if [[ -z $lap ]]; then
  lap=$build/soak/lap
  if [[ ! -f $lap/gps.nmea ]]; then
    echo "soak.sh: making the 60 s lap bundle in $lap" >&2
    "$monoalt" simulate --quiet --texture "$root/data/textures/aerial_construction_roads_1.jpg" \
      --horizon "$root/data/horizon/horizon_mountains_meadow_1.jpg" --out "$lap" --altitude 30 --speed 12 \
      --duration 60 --seed 15 --codec h264
  fi
fi
lap=$(cd "$lap" && pwd)
out=${3:-$build/soak/run-$(date -u +%Y%m%dT%H%M%SZ)}
mkdir -p "$out"
out=$(cd "$out" && pwd)

# --- the looped bundle: lap k shifted by k laps in time and by k laps' displacement in position ---
bundle=$out/bundle
mkdir -p "$bundle"
laps=$(python3 - "$lap" "$bundle" "$minutes" << 'EOF'
import math, os, sys, datetime
lap, out, minutes = sys.argv[1], sys.argv[2], int(sys.argv[3])

def frames(path):
    rows = [l.split(",") for l in open(path).read().split("\n")[1:] if l.strip()]
    return [float(r[1]) for r in rows]

down = frames(lap + "/down.csv")
period = (down[-1] - down[0]) / (len(down) - 1)
lap_s = down[-1] - down[0] + period
laps = math.ceil(minutes * 60 / lap_s) + 1  # gpsfake plays slower than real time: never short
streams = ["down"] + (["forward"] if os.path.exists(lap + "/forward.mkv") else [])
for s in streams:
    utc = frames(lap + "/" + s + ".csv")
    with open(out + "/" + s + ".csv", "w") as f:
        f.write("frame,utc\n")
        n = 0
        for k in range(laps):
            for t in utc:
                f.write("%d,%.6f\n" % (n, t + k * lap_s))
                n += 1
    with open(out + "/" + s + ".list", "w") as f:
        f.write(("file '%s/%s.mkv'\n" % (lap, s)) * laps)

def checksum(body):
    c = 0
    for ch in body:
        c ^= ord(ch)
    return "%02X" % c

def deg(v, hemi):
    d = int(float(v) / 100)
    x = d + (float(v) - 100 * d) / 60
    return -x if hemi in "SW" else x

def ddmm(x, lat):
    hemi = ("N" if x >= 0 else "S") if lat else ("E" if x >= 0 else "W")
    x = abs(x)
    d = int(x)
    return ("%02d%09.6f" if lat else "%03d%09.6f") % (d, (x - d) * 60), hemi

# Epochs: time of day from each sentence, the date from the RMCs; positions from the GGAs.
lines = [l.strip() for l in open(lap + "/gps.nmea") if l.startswith("$")]
day = None
epochs = []  # (utc, [sentence fields])
for l in lines:
    f = l[1:l.index("*")].split(",")
    kind = f[0][2:]
    if kind == "RMC" and len(f) > 9 and f[9]:
        day = datetime.datetime.strptime(f[9], "%d%m%y").replace(tzinfo=datetime.timezone.utc)
    if day is None or kind not in ("RMC", "GGA", "VTG"):
        continue
    if kind != "VTG":
        hh = f[1]
        t = day.timestamp() + int(hh[0:2]) * 3600 + int(hh[2:4]) * 60 + float(hh[4:])
    epochs.append((t, f))
first = down[0]
def position(at):
    for t, f in epochs:
        if f[0].endswith("GGA") and t >= at - 1e-6:
            return deg(f[2], f[3]), deg(f[4], f[5])
    raise SystemExit("soak.sh: error: %s/gps.nmea ends before the frames" % lap)
lat0, lon0 = position(first)
lat1, lon1 = position(first + lap_s)
with open(out + "/gps.nmea", "w") as o:
    for k in range(laps):
        for t, f in epochs:
            if (k > 0 and t < first) or t >= first + lap_s:
                continue
            f = list(f)
            shifted = datetime.datetime.fromtimestamp(t + k * lap_s, datetime.timezone.utc)
            hhmmss = shifted.strftime("%H%M%S") + ("%.2f" % (shifted.microsecond / 1e6))[1:]
            kind = f[0][2:]
            if kind in ("RMC", "GGA"):
                f[1] = hhmmss
                la, lo = (3, 5) if kind == "RMC" else (2, 4)
                f[la], f[la + 1] = ddmm(deg(f[la], f[la + 1]) + k * (lat1 - lat0), True)
                f[lo], f[lo + 1] = ddmm(deg(f[lo], f[lo + 1]) + k * (lon1 - lon0), False)
                if kind == "RMC":
                    f[9] = shifted.strftime("%d%m%y")
            body = ",".join(f)
            o.write("$%s*%s\r\n" % (body, checksum(body)))
print(laps)
EOF
)
for s in down forward; do
  [[ -f $bundle/$s.list ]] || continue
  ffmpeg -v error -y -f concat -safe 0 -i "$bundle/$s.list" -c copy "$bundle/$s.mkv"
done
[[ -f $lap/flight.yaml ]] && cp "$lap/flight.yaml" "$bundle/"

# --- gpsfake first, then the daemon (the playback follows the GPS either way) ---
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
socket=$out/ctl.sock
gpsfake -1 -q -c 0.0333 -P "$port" "$bundle/gps.nmea" > "$out/gpsfake.log" 2>&1 &
fake=$!
"$monoalt" run --headless --from-bundle "$bundle" --socket "$socket" --set dac.kind=csv \
  --set dac.csv_path="$out/dac.csv" --set gps.host=127.0.0.1 --set gps.port="$port" > "$out/run.log" 2>&1 &
pid=$!
cleanup() {
  kill -TERM $pid 2> /dev/null && wait $pid 2> /dev/null || true
  kill -TERM $fake 2> /dev/null || true
  pkill -TERM -P $fake 2> /dev/null || true
}
trap cleanup EXIT
ctl() { "$monoalt" ctl --socket "$socket" "$@" 2> /dev/null || true; }
auto() {
  local i
  for ((i = 0; i < 50; ++i)); do
    [[ $(ctl auto) == "OK AUTO" ]] && return 0
    sleep 0.2
  done
  return 1
}
sleep 3
auto || echo "soak.sh: warning: AUTO refused at start: $(ctl auto)" >&2

# --- one row every 10 s ---
csv=$out/soak.csv
echo "t_s,utc,mode,rss_mb,down_frames,down_drops,down_latency_median_ms,down_latency_p99_ms,forward_frames,forward_drops,forward_latency_median_ms,forward_latency_p99_ms,gps_fixes,altitude_age_s,alarms,auto_requests" > "$csv"
start=$(date +%s)
end=$((start + minutes * 60))
auto_requests=1
while (($(date +%s) < end)); do
  kill -0 $pid 2> /dev/null || { echo "soak.sh: error: the daemon exited early (see $out/run.log)" >&2; break; }
  status=$(ctl status)
  rss=$(awk '/VmRSS/{printf "%.1f", $2/1024}' /proc/$pid/status)
  # A GPS that goes silent (gpsfake stalled on a busy machine) ends AUTO by design: ask again, counted.
  if grep -q "^mode: MANUAL" <<< "$status"; then
    auto_requests=$((auto_requests + 1))
    auto || true
  fi
  awk -v t=$(($(date +%s) - start)) -v rss="$rss" -v req=$auto_requests '
    /^mode:/ {mode = $2}
    /^utc:/ {utc = $2}
    /^altitude_m:/ {match($0, /age [-0-9.na]+/); age = substr($0, RSTART + 4, RLENGTH - 4)}
    /^gps:/ {match($0, /[0-9]+ fixes/); fixes = substr($0, RSTART, RLENGTH - 6)}
    /^(down|forward): (up|DOWN)/ {
      s = $1; sub(":", "", s)
      match($0, /[0-9]+ frames/); fr[s] = substr($0, RSTART, RLENGTH - 7)
      match($0, /[0-9]+ drops/); dr[s] = substr($0, RSTART, RLENGTH - 6)
      match($0, /median [-0-9.na]+/); med[s] = substr($0, RSTART + 7, RLENGTH - 7)
      match($0, /p99 [-0-9.na]+/); p99[s] = substr($0, RSTART + 4, RLENGTH - 4)
    }
    /^alarms:/ {alarms = $2}
    END {
      printf "%d,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%d\n", t, utc, mode, rss, fr["down"], dr["down"], med["down"],
             p99["down"], fr["forward"], dr["forward"], med["forward"], p99["forward"], fixes, age, alarms, req
    }' <<< "$status" >> "$csv"
  sleep 10
done
final=$(ctl status)
kill -TERM $pid
code=0
wait $pid || code=$?
trap - EXIT
kill -TERM $fake 2> /dev/null || true
pkill -TERM -P $fake 2> /dev/null || true
echo "$final" > "$out/final_status.txt"

# --- the summary line ---
python3 - "$csv" "$out/run.log" "$code" "$minutes" << 'EOF'
import csv, re, sys
rows = list(csv.DictReader(open(sys.argv[1])))
log = open(sys.argv[2]).read()
code, minutes = int(sys.argv[3]), int(sys.argv[4])
if not rows:
    print("soak: no sample taken (see %s)" % sys.argv[2]); sys.exit(1)
num = lambda r, k: float(r[k]) if r[k] not in ("", "nan") else float("nan")
rss = [num(r, "rss_mb") for r in rows]
t = [num(r, "t_s") for r in rows]
# The drift of the memory over the run's second half (the first minutes fill caches and pools).
half = [i for i in range(len(rows)) if t[i] >= t[-1] / 2]
slope = 0.0
if len(half) >= 2:
    xs = [t[i] / 3600 for i in half]; ys = [rss[i] for i in half]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    den = sum((x - mx) ** 2 for x in xs)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / den if den > 0 else 0.0
def worst(k):
    v = [num(r, k) for r in rows if r[k] not in ("", "nan")]
    return max(v) if v else float("nan")
last = rows[-1]
stale = sum(1 for r in rows if r["altitude_age_s"] in ("", "nan") or num(r, "altitude_age_s") > 0.5)
missed = sum(1 for r in rows if not r["mode"])
m = re.findall(r"(down|forward): (\d+) frames, (\d+) dropped, latency frame->D/A median ([0-9.]+) ms p99 ([0-9.]+) ms", log)
final = "; ".join("%s %s frames %s dropped median %s p99 %s ms" % x for x in m)
alarms = sorted(set(re.findall(r"ALARM ([a-z ]+):", log)))
print("soak: %d min (%d samples), RSS %.1f -> %.1f MB (max %.1f, %+.1f MB/h over the second half), latency p99 "
      "worst down %.3f ms forward %.3f ms, drops down %s forward %s, AUTO asked %s times, %d samples with no altitude "
      "for over 0.5 s, %d status requests unanswered, alarms seen: %s; at stop: %s; daemon exit %d"
      % (minutes, len(rows), rss[0], rss[-1], max(rss), slope, worst("down_latency_p99_ms"),
         worst("forward_latency_p99_ms"), last["down_drops"], last["forward_drops"], last["auto_requests"], stale,
         missed, ", ".join(alarms) or "none", final or "none", code))
EOF
echo "soak.sh: figures in $csv" >&2
exit $code
