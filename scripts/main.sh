#!/usr/bin/env bash
# The main job, with no hardware: the paper's four-setting study on the virtual robot
# (`ilcan experiment`, lockstep on the in-process bus; the default robot is `--realism real`,
# issue 17), its table on the terminal, results.json and the plots in
# ${ILCAN_STUDY_DIR:-ilcan-study}/. Extra arguments go to `ilcan experiment` (e.g. --seed 3
# --mismatch 0.5 --iterations 5, or --realism paper for the robot of the study up to stop 24).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${ILCAN_JOBS:-$(nproc)}
out=${ILCAN_STUDY_DIR:-ilcan-study}
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$jobs" --target ilcan
ilcan=./build/apps/ilcan

echo; echo "\$ ilcan busload config/default.yaml"
$ilcan busload config/default.yaml
echo; echo "\$ ilcan experiment --out $out --force $*"
$ilcan experiment --out "$out" --force --jobs "$jobs" "$@"
echo; echo "\$ /usr/bin/python3 scripts/plot_study.py $out"
/usr/bin/python3 scripts/plot_study.py "$out"
echo; echo "table above; results in $out/results.json, plots in $out/fig*.png"
