#!/usr/bin/env bash
# A stand-in for the six viewtour stages, for the runner's tests: installed as
# viewtour-<stage> (a symlink), it answers --describe like StageMain and writes an output whose
# bytes depend only on its output-affecting options and its inputs' bytes.
# Test hooks: a mesh starting with BAD fails with exit 3; FAKE_STAGE_SLEEP_<stage>=S writes a
# partial output, records its pid in FAKE_STAGE_PIDFILE and sleeps S seconds before finishing.
set -euo pipefail
stage=$(basename "$0"); stage=${stage#viewtour-}
common='{"name":"threads","type":"int","default":0,"min":0,"max":4096,"affects_output":false,"required":false},
 {"name":"log_level","type":"string","default":"info","choices":["trace","debug","info","warn","error","off"],"affects_output":false,"required":false},
 {"name":"output","type":"output","default":null,"affects_output":false,"required":true}'
profile='{"name":"profile","type":"string","default":"mavic3e","choices":["mavic3e","m350","px4_x500"],"affects_output":true}'
battery='{"name":"battery_wh","type":"double","default":77,"min":0,"max":1000000,"affects_output":true}'
input() { echo "{\"name\":\"$1\",\"type\":\"input\",\"default\":null,\"affects_output\":false,\"required\":${2:-true}}"; }
case $stage in
  surface) opts="$(input mesh),
 {\"name\":\"sample_spacing\",\"type\":\"double\",\"default\":0.5,\"min\":0.001,\"max\":1000,\"affects_output\":true},
 {\"name\":\"scale\",\"type\":\"double\",\"default\":1.0,\"min\":1e-9,\"affects_output\":true},
 {\"name\":\"up_axis\",\"type\":\"string\",\"default\":\"auto\",\"choices\":[\"auto\",\"z\",\"y\"],\"affects_output\":true}" ;;
  viewpoints) opts="$(input surface),
 {\"name\":\"viewpoint_spacing\",\"type\":\"double\",\"default\":2.0,\"min\":0.01,\"affects_output\":true},
 {\"name\":\"focal_mm\",\"type\":\"double\",\"default\":8.8,\"min\":0.1,\"affects_output\":true},
 {\"name\":\"image_width\",\"type\":\"int\",\"default\":5472,\"min\":1,\"affects_output\":true},
 {\"name\":\"pitch_deg\",\"type\":\"double_list\",\"default\":[-10,-45,-80],\"min\":-90,\"max\":90,\"affects_output\":true},
 {\"name\":\"start\",\"type\":\"json\",\"default\":\"auto\",\"affects_output\":true}, $profile,
 {\"name\":\"gimbal_pitch_deg\",\"type\":\"double_list\",\"default\":[-90,35],\"min\":-180,\"max\":90,\"affects_output\":true}" ;;
  visibility) opts="$(input surface), $(input viewpoints),
 {\"name\":\"min_views\",\"type\":\"int\",\"default\":3,\"min\":1,\"affects_output\":true}" ;;
  graph) opts="$(input surface), $(input viewpoints),
 {\"name\":\"adjacency_radius\",\"type\":\"double\",\"default\":20,\"min\":0,\"affects_output\":true}" ;;
  optimize) opts="$(input viewpoints), $(input visibility), $(input graph),
 {\"name\":\"time_limit\",\"type\":\"double\",\"default\":10,\"min\":0,\"affects_output\":true},
 {\"name\":\"seed\",\"type\":\"int\",\"default\":1,\"min\":0,\"affects_output\":true},
 {\"name\":\"solver\",\"type\":\"string\",\"default\":\"ga\",\"choices\":[\"ga\",\"greedy\",\"mip\"],\"affects_output\":true}, $profile, $battery" ;;
  export) opts="$(input surface), $(input viewpoints), $(input graph), $(input solution), $(input visibility false),
 {\"name\":\"focal_mm\",\"type\":\"double\",\"default\":8.8,\"min\":0.1,\"affects_output\":true}, $profile, $battery" ;;
  *) echo "fake_stage: unknown stage $stage" >&2; exit 1 ;;
esac
if [[ " $* " == *" --describe "* ]]; then
  echo "{\"stage\":\"viewtour-$stage\",\"version\":\"${FAKE_STAGE_VERSION:-0.1.0}\",\"options\":[$opts, $common]}"
  exit 0
fi
if [[ " $* " == *" --version "* ]]; then echo "viewtour-$stage ${FAKE_STAGE_VERSION:-0.1.0}"; exit 0; fi
output="" ; body="stage $stage"$'\n'
while [[ $# -gt 0 ]]; do
  name=${1#--}; value=${2:-}; shift 2 || { echo "viewtour-$stage: error: --$name: missing value" >&2; exit 2; }
  case $name in
    output) output=$value ;;
    mesh)  # a file, a folder, a glob or a comma-separated list (common/mesh_files.h)
      IFS=, read -ra items <<< "$value"
      for item in "${items[@]}"; do
        if [[ -d $item ]]; then files=("$item"/*.obj); else files=($item); fi
        for f in "${files[@]}"; do
          [[ -e $f ]] || { echo "viewtour-$stage: error: $f: not found, expected a file" >&2; exit 3; }
          if head -c 3 "$f" | grep -q BAD; then
            echo "viewtour-$stage: error: $f: line 1: bad vertex, expected 'v x y z'" >&2; exit 3
          fi
          body+="input $name $(sha256sum "$f" | cut -c1-64)"$'\n'
        done
      done ;;
    surface|viewpoints|visibility|graph|solution)
      [[ -e $value ]] || { echo "viewtour-$stage: error: $value: not found, expected a file" >&2; exit 3; }
      if [[ $name == mesh ]] && head -c 3 "$value" | grep -q BAD; then
        echo "viewtour-$stage: error: $value: line 1: bad vertex, expected 'v x y z'" >&2; exit 3
      fi
      body+="input $name $(sha256sum "$value" | cut -c1-64)"$'\n' ;;
    threads|log_level) ;;
    *) body+="option $name $value"$'\n' ;;
  esac
done
[[ -n $output ]] || { echo "viewtour-$stage: error: --output is required" >&2; exit 2; }
echo "[viewtour-$stage] info fake run"
sleep_var="FAKE_STAGE_SLEEP_$stage"
if [[ $stage == export ]]; then target="$output/plan.csv"; mkdir -p "$output"; else target=$output; fi
if [[ -n ${!sleep_var:-} ]]; then
  printf 'partial' > "$target"
  [[ -n ${FAKE_STAGE_PIDFILE:-} ]] && echo $$ > "$FAKE_STAGE_PIDFILE"
  sleep "${!sleep_var}"
fi
printf '%s' "$body" > "$target.tmp" && mv "$target.tmp" "$target"
echo "[viewtour-$stage] info done in 0.01 s, peak memory 1.0 MB"
