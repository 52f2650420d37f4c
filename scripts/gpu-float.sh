#!/bin/bash
# Issue 10's buoyancy at three resolutions on the GPU machine: the density-500 box of
# tests/rigid.rs (`a_box_of_density_500_floats_half_submerged`) at 5, 10 and 20 spacings of
# height on the GPU backend. Needs the release test binary in .gpu/rigid-test
# (`cargo test --release --test rigid --no-run`) and the loader debs in .gl/.
for f in .gl/*.deb; do dpkg -x $f / >/dev/null 2>&1; done; ldconfig
export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader | tee $OUT/gpu.txt
for s in 0.025 0.0125 0.00625; do
  echo "== spacing $s"
  FLOAT_SPACING=$s FLOAT_BACKEND=gpu timeout 170 .gpu/rigid-test --ignored --nocapture a_box_of_density_500 > $OUT/float_$s.txt 2>&1
  echo "rc=$?" >> $OUT/float_$s.txt
  grep -E "spacing|t 1.50|panicked|submerged fraction [0-9.]+," $OUT/float_$s.txt | tail -4
done
