#!/bin/sh
# ctest entry for the [v4l2] tests: runs test_v4l2 once inside ../shared/tools/v4l2vm's
# qemu guest (vivid + v4l2loopback). Exits 77 (ctest: skipped) where the tool is absent, as
# on a user's machine: there a real camera and `modprobe v4l2loopback` replace it.
# Usage: run_in_guest.sh SOURCE_DIR TEST_EXECUTABLE
set -eu
vm="$1/../shared/tools/v4l2vm/run.sh"
if [ ! -x "$vm" ]; then
  echo "SKIPPED: $vm not found; the V4L2 tests need vivid and v4l2loopback devices"
  exit 77
fi
V4L2LOOPBACK=1 exec "$vm" -- "$2" --order decl --reporter compact
