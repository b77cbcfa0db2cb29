#!/usr/bin/env bash
# A stand-in for the six viewtour stages, for the runner's tests: installed as
# viewtour-<stage> (a symlink), it answers --describe like StageMain and writes an output whose
# bytes depend only on its output-affecting options and its inputs' bytes.
# Test hooks: a mesh starting with BAD fails with exit 3; FAKE_STAGE_SLEEP_<stage>=S writes a
# partial output, records its pid in FAKE_STAGE_PIDFILE and sleeps S seconds before finishing;
# FAKE_STAGE_FAIL_ONCE=FILE with FAKE_STAGE_FAIL_TASK=I/T makes optimize's region task I/T fail
# (exit 1) while FILE does not exist, creating it (so the next attempt succeeds).
# optimize's decomposition (the contract of stages/optimize): --region_task I/T writes a part
# holding the regions r % T == I of R regions (--regions, 0: 3), --merge_parts a,b,c checks the
# parts (same inputs and options, every region once; else exit 3) and writes the plain output.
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
 {\"name\":\"solver\",\"type\":\"string\",\"default\":\"ga\",\"choices\":[\"ga\",\"greedy\",\"mip\"],\"affects_output\":true}, $profile, $battery,
 {\"name\":\"regions\",\"type\":\"int\",\"default\":0,\"min\":0,\"max\":100000,\"affects_output\":true},
 {\"name\":\"region_viewpoints\",\"type\":\"int\",\"default\":200,\"min\":1,\"affects_output\":true},
 {\"name\":\"region_task\",\"type\":\"string\",\"default\":\"\",\"affects_output\":false},
 {\"name\":\"merge_parts\",\"type\":\"string\",\"default\":\"\",\"affects_output\":false}" ;;
  export) opts="$(input surface), $(input viewpoints), $(input graph), $(input solution), $(input visibility false),
 {\"name\":\"focal_mm\",\"type\":\"double\",\"default\":8.8,\"min\":0.1,\"affects_output\":true}, $profile, $battery" ;;
  *) echo "fake_stage: unknown stage $stage" >&2; exit 1 ;;
esac
if [[ " $* " == *" --describe "* ]]; then
  echo "{\"stage\":\"viewtour-$stage\",\"version\":\"${FAKE_STAGE_VERSION:-0.1.0}\",\"options\":[$opts, $common]}"
  exit 0
fi
if [[ " $* " == *" --version "* ]]; then echo "viewtour-$stage ${FAKE_STAGE_VERSION:-0.1.0}"; exit 0; fi
output="" ; body="stage $stage"$'\n' ; region_task="" ; merge_parts="" ; regions=0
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
    region_task) region_task=$value ;;
    merge_parts) merge_parts=$value ;;
    regions) regions=$value; body+="option $name $value"$'\n' ;;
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
if [[ $regions == 0 ]]; then regions=3; fi
if [[ -n $region_task ]]; then
  task=${region_task%/*} tasks=${region_task#*/}
  if [[ -n ${FAKE_STAGE_FAIL_ONCE:-} && $region_task == "${FAKE_STAGE_FAIL_TASK:-}" && ! -e $FAKE_STAGE_FAIL_ONCE ]]; then
    touch "$FAKE_STAGE_FAIL_ONCE"
    echo "viewtour-$stage: error: injected fault in region task $region_task" >&2; exit 1
  fi
  part="part $region_task"$'\n'
  for ((r = 0; r < regions; ++r)); do (( r % tasks == task )) && part+="region $r"$'\n'; done
  printf '%s' "$part$body" > "$target.tmp" && mv "$target.tmp" "$target"
  exit 0
fi
if [[ -n $merge_parts ]]; then
  IFS=, read -ra parts <<< "$merge_parts"
  declare -A seen=()
  for f in "${parts[@]}"; do
    [[ -e $f ]] || { echo "viewtour-$stage: error: $f: not found, expected a solution part" >&2; exit 3; }
    if [[ "$(grep -v -e '^part ' -e '^region ' "$f")" != "$(printf '%s' "$body")" ]]; then
      echo "viewtour-$stage: error: $f: a part of other inputs or options" >&2; exit 3
    fi
    for r in $(sed -n 's/^region //p' "$f"); do
      [[ -z ${seen[$r]:-} ]] || { echo "viewtour-$stage: error: $f: region $r twice" >&2; exit 3; }
      seen[$r]=$f
    done
  done
  for ((r = 0; r < regions; ++r)); do
    [[ -n ${seen[$r]:-} ]] || { echo "viewtour-$stage: error: region $r missing from the parts" >&2; exit 3; }
  done
fi
printf '%s' "$body" > "$target.tmp" && mv "$target.tmp" "$target"
echo "[viewtour-$stage] info done in 0.01 s, peak memory 1.0 MB"
