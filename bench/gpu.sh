#!/usr/bin/env bash
# The thesis's configuration in one command (issue 12 item 5): Sponza at 1280x720, clipmap 128^3 and 256^3,
# SVO 512^3, and the dense grid as the oracle at 256^3 and 512^3 where the GPU memory budget allows (a
# configuration over the budget is listed as skipped; the others still run). Camera on its path and every
# object moving (`--scenario both`), the full-rate trace the thesis ran (`--preset reference`).
#
#   bench/gpu.sh                 -> bench/results/gpu/bench.json, bench.md (commit them, with the GPU named)
#   bench/gpu.sh --quick         -> out/gpu_quick/: a tiny version (atrium, 64x36, 16^3 lattices, 1 frame) that
#                                   runs on llvmpipe in well under a minute: what CI and tests/test_gpu_script.py run
#   bench/gpu.sh --out DIR ...   -> another folder; further options go to `vbct bench` (e.g. --frames 32)
#
# On a GPU the pass clock is 64-bit GL_TIME_ELAPSED queries, double-buffered (vbct/pass_clock.py); bench.json's
# `clock` says `gl_timer`, and `gl` names the GPU and the driver (GL_RENDERER, GL_VERSION). On llvmpipe the clock
# is glFinish + perf_counter and the numbers are CPU-rasterizer times, not a GPU measurement: the script says
# so when it ends. No GPU was available when this script was written (2026-12-17), so no GPU table is
# committed yet (bench/results/gpu/README.md).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

quick=0
out=""
extra=()
while (($#)); do
    case "$1" in
        --quick) quick=1 ;;
        --out) out="${2:?--out needs a folder}"; shift ;;
        --out=*) out="${1#--out=}" ;;
        -h|--help) sed -n '2,16p' "${BASH_SOURCE[0]}"; exit 0 ;;
        *) extra+=("$1") ;;
    esac
    shift
done

if ((quick)); then
    out="${out:-out/gpu_quick}"
    cmd=(python3 -m vbct.cli bench --scene atrium --size 64x36 --configs clipmap:16,svo:16,dense:16
         --frames 1 --warmup 0 --shadow-size 256 --preset reference --quick)
else
    out="${out:-bench/results/gpu}"
    cmd=(python3 -m vbct.cli bench --scene sponza --size 1280x720
         --configs clipmap:128,clipmap:256,svo:512,dense:256,dense:512 --frames 16 --warmup 4 --preset reference)
fi

"${cmd[@]}" --out "$out" ${extra[@]+"${extra[@]}"} >/dev/null
python3 - "$out/bench.json" "$quick" <<'PY'
import json, sys
doc = json.load(open(sys.argv[1]))
print(f"bench/gpu.sh: {sys.argv[1]}: {doc['gl']['renderer']} ({doc['gl']['version']}), clock {doc['clock']}")
for r in doc["runs"]:
    m = r.get("measurement")
    what = f"{m['frame_ms']['median']:.1f} ms median, {m['frame_ms']['p95']:.1f} ms p95" if m else r.get("skipped", r.get("absent"))
    print(f"  {r['structure']} {r['voxels']}^3: {what}")
if doc["clock"] != "gl_timer":
    print("bench/gpu.sh: not a GPU run (no GPU timer clock here): CPU-rasterizer times"
          + ("" if sys.argv[2] == "1" else "; do not commit them as the GPU table"))
PY
