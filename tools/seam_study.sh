#!/usr/bin/env bash
# The seam study behind CaptureBox's default overlap_frames (docs/validation.md, "Choosing the
# overlap"): the river's SequenceQuality over 1,000 endless frames for several cross-fade lengths,
# and the cost of each (particles per frame, and MarchingCubes' compute time over 30 frames).
# Usage: tools/seam_study.sh [graph] [overlaps...]   (default: graphs/river.yaml 0 1.5 3 4.5 6 9)
set -euo pipefail
cd "$(dirname "$0")/.."
graph=${1:-graphs/river.yaml}
shift || true
overlaps=("$@")
((${#overlaps[@]})) || overlaps=(0 1.5 3 4.5 6 9)
bin=build/bin/spillway
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
metric() {  # report node metric -> value
  python3 -c "
import json, sys
r = json.load(open(sys.argv[1]))
nodes = r['nodes'] if isinstance(r['nodes'], list) else [dict(name=k, **v) for k, v in r['nodes'].items()]
for n in nodes:
    if n['name'] == sys.argv[2]:
        m = n.get('metrics', {}).get(sys.argv[3])
        if m is None and sys.argv[3] == 'compute_seconds':
            print('%.2f' % n['compute_seconds']); break
        print('%.3f' % (m['last'] if isinstance(m, dict) else m)); break
" "$@"
}
echo "| overlap_frames | cell p01 | cell p99 | cell max | thin frames | count ratio | particles / weighted | flux std / source | surface compute, 30 frames (s) |"
echo "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
for L in "${overlaps[@]}"; do
  "$bin" run "$graph" --target quality --set "capture.overlap_frames=$L" --report "$tmp/q.json" >/dev/null 2>&1
  "$bin" run "$graph" --target surface --frames 0:29 --set "capture.overlap_frames=$L" --report "$tmp/s.json" >/dev/null 2>&1
  row="| $L"
  for m in cell_ratio_p01 cell_ratio_p99 cell_ratio_max thin_frames count_ratio unweighted_ratio flux_std_ratio; do
    row+=" | $(metric "$tmp/q.json" quality "$m")"
  done
  row+=" | $(metric "$tmp/s.json" surface compute_seconds) |"
  echo "$row"
done
