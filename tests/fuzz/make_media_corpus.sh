#!/usr/bin/env bash
# Makes the media seeds of corpus/media/ with the ffmpeg tool: tiny files of the containers,
# codecs and pixel formats persona meets, a few frames each. Run from anywhere; the files
# are committed, so this only documents how they were made.
set -euo pipefail
out="$(dirname "$0")/corpus/media"
mkdir -p "$out"
ff() { ffmpeg -v error -y -f lavfi -i "testsrc=size=$1:rate=5:duration=$2" "${@:3}"; }
ff 32x32 0.6 -c:v libx264 -preset ultrafast -pix_fmt yuv420p -movflags +faststart "$out/valid_h264.mp4"
ff 24x16 0.4 -c:v libx264 -preset ultrafast -pix_fmt yuv444p -metadata:s:v:0 rotate=90 \
  "$out/valid_h264_444_rotated.mp4"
ff 16x16 0.4 -c:v libvpx-vp9 -deadline realtime -pix_fmt yuv420p "$out/valid_vp9.webm"
ff 16x16 0.4 -c:v mjpeg -pix_fmt yuvj422p "$out/valid_mjpeg.avi"
ff 16x16 0.4 -c:v ffv1 -pix_fmt yuv420p10le "$out/valid_ffv1_10bit.mkv"
ff 16x16 0.4 -pix_fmt yuv420p -f yuv4mpegpipe "$out/valid_raw.y4m"
ff 8x8 0.2 -frames:v 1 -c:v png "$out/valid_image.png"
ffmpeg -v error -y -f lavfi -i "sine=frequency=440:duration=0.1" -c:a libopus "$out/audio_only.ogg"
head -c 1200 "$out/valid_h264.mp4" > "$out/truncated_h264.mp4"
