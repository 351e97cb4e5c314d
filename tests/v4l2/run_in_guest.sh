#!/bin/sh
# ctest entry for the [v4l2] tests: runs test_v4l2 once inside ../shared/tools/v4l2vm's
# qemu guest (vivid + v4l2loopback). Exits 77 (ctest: skipped) where the tool is absent, as
# on a user's machine: there a real camera and `modprobe v4l2loopback` replace it.
# Usage: run_in_guest.sh SOURCE_DIR TEST_EXECUTABLE [TEST_SPEC]   (TEST_SPEC: Catch2's, e.g. a tag)
set -eu
vm="$1/../shared/tools/v4l2vm/run.sh"
if [ ! -x "$vm" ]; then
  echo "SKIPPED: $vm not found; the V4L2 tests need vivid and v4l2loopback devices"
  exit 77
fi
# The puppet case holds two models and builds a third: memory and time for them under TCG.
# The guest CPU has no AVX2 (emulated by qemu's TCG since 7.2): with it, the Release binary
# once segfaulted in the transfer's AVX2 loop at valid indices after ~95 s of the camera
# puppet, which neither an ASan build in the guest (800 s), a gather stress test in the guest
# (150 s), nor the host's soak and fuzzers reproduce; the cause is not found. What this suite
# tests is V4L2, so the guest runs the scalar kernels (tested equal to the AVX2 ones).
# v4l2loopback keeps 8 buffers, not 2: a reader slower than the writer then reads a buffer
# being rewritten less often (the puppet test reads 60 fps side by side under emulation).
LOOPBACK_OPTS="video_nr=10 card_label=loopcam exclusive_caps=0 max_buffers=8" \
V4L2LOOPBACK=1 V4L2VM_CPU=Nehalem V4L2VM_MEM=4096 V4L2VM_TIMEOUT=2100 exec "$vm" -- "$2" ${3:+"$3"} --order decl --reporter compact
