// The per-frame record: one frame's journey through the flow graph. The source creates
// it, every stage reads and adds to it in turn, the sink writes it out. Exactly one node
// works on a record at a time, so it needs no locking.
#pragma once

#include <chrono>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "geometry/pose.hpp"
#include "texture/lighting.hpp"
#include "texture/mouth_interior.hpp"

namespace persona {

using FrameClock = std::chrono::steady_clock;

struct FrameRecord {
  std::int64_t index = 0;          // 0, 1, 2, ... in graph entry order (the sequencer's key)
  std::int64_t pts = 0;            // in the source's time base, carried to the output untouched
  FrameClock::time_point arrival;  // V4L2 buffer time, or decode completion
  cv::Mat image;                   // BGR8, upright; a stage may replace it with its output
  std::vector<double> stage_ms;    // milliseconds spent in each stage, by stage position
  // The puppetry stages add their results here (landmarks, pose, flow, mesh, texture).
  std::vector<cv::Point2f> landmarks;  // track: the driver's 68 landmarks; empty: no face
  // track: the first frame of a face's track (found anew: at the start, after a loss or a shot
  // cut). The stages after it forget what earlier frames left them (warm starts, smoothing).
  bool new_track = false;
  std::optional<Pose> pose;  // pose: the driver's head in the camera
  Camera camera;             // pose: the camera assumed for the frame
  cv::Mat3f driver_delta;    // driver_flow: 3-D translation field on the driver mesh (cm)
  std::vector<cv::Point2f> driver_fiducials;  // driver_flow: the 49 fiducials on the driver grid
  // driver_flow: the frame's light (texture/lighting.hpp), if it could be fitted
  std::optional<Illumination> driver_light;
  cv::Mat3f puppet_displacement;  // transfer: displacement of the puppet's mean mesh (cm)
  // transfer: the inner-lip gap of the driver's fiducials and of the puppet's mean landmarks
  // moved by the displacement, each in its inter-ocular distance; NaN: no face
  cv::Vec2d mouth_gaps{std::numeric_limits<double>::quiet_NaN(),
                       std::numeric_limits<double>::quiet_NaN()};
  // transfer: its roughness over the driver's (transfer/roughness.hpp); NaN: no face
  double roughness = std::numeric_limits<double>::quiet_NaN();
  cv::Mat3f texture;     // texture: the puppet's texture for this frame (BGR, 0-255)
  cv::Mat2f texture_uv;  // texture: where `texture` holds each mean-grid point; empty: there
  // texture (neutral mode): the photos' mouth interior for the deformed lips
  // (texture/mouth_interior.hpp); empty colour: none
  MouthPatch mouth_interior;
};

using RecordPtr = std::shared_ptr<FrameRecord>;

}  // namespace persona
