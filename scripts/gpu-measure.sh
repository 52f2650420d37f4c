#!/bin/bash
# The GPU measurements owed by issues 9 and 13: DFSPH and WCSPH steps with the fluid pass at
# 4K and 8K at 1M particles, and the dam break cost per simulated second. Run from the repo root
# on the GPU machine with a release binary in .gpu/tidal and the Vulkan loader debs in .gl/
# (the device tool's convention); results land in $OUT.
for f in .gl/*.deb; do dpkg -x $f / >/dev/null 2>&1; done; ldconfig
export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
T=.gpu/tidal
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/gpu.txt
b() { local name=$1; shift; echo "== $name: $*"; timeout ${TL:-120} $T "$@" > $OUT/$name.txt 2>&1; echo "rc=$?" >> $OUT/$name.txt; tail -32 $OUT/$name.txt; }
TL=110 b dfsph_1m_4k bench stages --particles 1000000 --frames 20 --pass fluid --size 3840x2160 --set 'simulation.solver="dfsph"' --json $OUT/dfsph_1m_4k.json
[ -z "$GPU_MIN$GPU_GEOM" ] && TL=80 b wcsph_1m_4k bench stages --particles 1000000 --frames 20 --pass fluid --size 3840x2160 --json $OUT/wcsph_1m_4k.json
# GPU_LEAN=1 skips the 8K run, GPU_MIN=1 runs only the DFSPH step and the dam break cost (for a
# session with little device time left), GPU_GEOM=1 only the DFSPH step and issue 10's pair.
[ -z "$GPU_LEAN$GPU_MIN$GPU_GEOM" ] && TL=60 b dfsph_1m_8k bench stages --particles 1000000 --frames 10 --pass fluid --size 7680x4320 --set 'simulation.solver="dfsph"'
[ -z "$GPU_GEOM" ] && TL=110 b dambreak_1m bench dambreak --particles 1000000 --seconds 0.05 --run simulation.solver=dfsph --run simulation.solver=wcsph --run simulation.solver=wcsph,simulation.speed_of_sound=120 --json $OUT/dambreak_1m.json --chart $OUT/dambreak_1m.png
# Issue 10: the step with obstacle_dam's boundary particles beside the empty-box dam break, both at 1M.
[ -z "$GPU_MIN" ] && TL=75 b obstacle_dam_1m bench stages --scene obstacle_dam --particles 1000000 --frames 20 --size 640x360 --json $OUT/obstacle_dam_1m.json
[ -z "$GPU_MIN" ] && TL=75 b dam_break_1m bench stages --scene dam_break --particles 1000000 --frames 20 --size 640x360 --set diffuse.enabled=false --json $OUT/dam_break_1m.json
# The same dam break with Adami's wall pressure: what its boundary kernel costs per step at 1M.
[ -z "$GPU_MIN$GPU_GEOM" ] && TL=60 b dam_break_1m_adami bench stages --scene dam_break --particles 1000000 --frames 20 --size 640x360 --set diffuse.enabled=false --set 'simulation.wall_pressure="adami"' --json $OUT/dam_break_1m_adami.json
