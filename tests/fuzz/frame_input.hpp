// The per-frame fuzz target: a short stream through the stages of `persona run --mode
// composite` (track, pose, driver_flow, transfer, texture, render, mark) with the sample
// models. What the libFuzzer program fuzz_frame calls and what test_fuzz_frame replays.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace persona::fuzz {

/// One frame of a stream: how it is made from the stream's picture and what is injected.
struct FuzzFrame {
  enum : std::uint8_t {
    kTrack = 1,    ///< landmarks from the track stage (else `landmarks`)
    kSetPose = 2,  ///< the pose from `pose` (else solved from the landmarks)
    kNoFace = 4,   ///< no landmarks at all (when not tracked)
    kInvert = 8,   ///< the picture's colours inverted on this frame
  };
  std::uint8_t how = kTrack;
  std::uint8_t shift = 0;              ///< the picture moved right by this many pixels, wrapping
  std::array<float, 136> landmarks{};  ///< 68 points (x, y) in frame pixels
  std::array<float, 6> pose{};         ///< Rodrigues rotation, translation (cm)
};

/// A stream: the frame size, a small picture scaled up to it, and up to 4 frames.
struct FuzzStream {
  int width = 0, height = 0;  ///< 16-1024 x 16-768
  cv::Mat3b picture;          ///< 1-96 px a side, BGR
  bool nearest = false;       ///< scaled up by nearest neighbour (else bilinear)
  std::vector<FuzzFrame> frames;
};

/// The input's bytes as a stream, and back. Every byte string decodes (sizes are taken modulo
/// their ranges, missing bytes read as zeros), so the fuzzer's mutations all reach the stages.
/// Layout, little-endian: u16 width, u16 height, u8 picture width, u8 picture height, u8
/// flags (bit 0: nearest), the picture's BGR bytes row by row, u8 frame count, then per
/// frame: u8 how, u8 shift, 2 bytes unused, 136 float32 landmarks, 6 float32 pose.
FuzzStream decode_stream(const std::uint8_t* data, std::size_t size);
std::string encode_stream(const FuzzStream& stream);

/// The folder holding obama.persona (the puppet) and aoc.persona (the driver model): the
/// environment's PERSONA_FUZZ_MODELS, else the main build's tests/models.
std::filesystem::path fuzz_models_dir();

/// Loads the models and makes the stages (seconds; the first call of frame() does it too).
void prepare_frame();

/// Runs the stream through the stages, configured for its size (a new stream, so an input's
/// result does not depend on the inputs before it). Every frame must come out as a BGR frame
/// of the size the stages announced, with finite fields between the stages; a
/// std::runtime_error (a clear error) ends the stream and is caught here. Anything else (a
/// crash, a sanitizer report, another exception, a std::logic_error thrown here for a frame
/// that breaks those rules) is a bug. Returns the number of frames that came out;
/// `puppet_frames`, if given, counts those that got as far as a puppet texture.
int frame(const std::uint8_t* data, std::size_t size, int* puppet_frames = nullptr);

}  // namespace persona::fuzz
