#!/usr/bin/env bash
# The benchmark and cross-device golden run made on the GPU machine. Expects prebuilt binaries
# in bin/ (tidal, golden-test, stages-bench) and writes logs and JSON reports to $OUT.
set -u
B=./bin/tidal
O=${OUT:-/tmp/tidal-gpu}
mkdir -p "$O"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>&1
$B info 2>&1
echo "== goldens (NVIDIA vs lavapipe)"
TIDAL_GOLDEN_DIR="$PWD/tests/golden" ./bin/golden-test --nocapture --test-threads 1 2>&1 | grep -E "golden |test result|FLIP" | tee "$O/golden.txt"
echo "== stages, normals pass"
for n in 65536 1048576 10000000; do
  j="$O/stages_$n.json"; [ $n = 65536 ] && j=/tmp/stages_$n.json
  $B bench stages --particles $n --frames 20 --json "$j" 2>&1 | grep -v "^bench:" | tail -16
done
echo "== stages, fluid pass"
for s in 1280x720 1920x1080; do for n in 65536 1048576; do
  j="$O/fluid_${n}_$s.json"; [ $s = 1280x720 ] && j="/tmp/fluid_${n}_$s.json"
  $B bench stages --pass fluid --size $s --particles $n --frames 20 --json "$j" 2>&1 | grep -v "^bench:" | tail -16
done; done
echo "== figure9"
$B bench figure9 --frames 15 --max-particles 10000000 --json "$O/figure9.json" 2>&1 | grep -v "^bench:"
$B bench figure9 --pass fluid --frames 10 --max-particles 1048576 --json "$O/figure9_fluid.json" 2>&1 | grep -v "^bench:"
echo "== micro"
TIDAL_BENCH_SIZES=65536,1048576,4194304 ./bin/stages-bench 2>&1
echo "== render"
( time $B render cube_drop --progress plain --frames 30 --out /tmp/o ) 2>&1 | tail -20
