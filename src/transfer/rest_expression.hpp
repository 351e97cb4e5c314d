// The puppet's face at the driver's rest, beyond the paper. The paper moves the driver's
// deviation from its mean onto the puppet's mean, so whatever the driver's mean expression
// is shows as the puppet's: two collections of different habits (a person talking in one,
// quiet in the other) then disagree about the mouth in every frame. Measured with a puppet
// of speech photos (mean inner-lip gap 0.08 inter-ocular) on 12 drivers whose own medians
// ranged 0.004-0.17, the output's median gap was 0.06-0.11 whatever the driver did: a
// closed-mouth smile showed teeth, a talker's wide mouth opened half as far.
//
// The rest moves the puppet's mean fiducials along its own mouth-opening mode (the
// least-squares regression of its photos' fiducials on their inner-lip gap: how this face's
// lips and jaw move together) until its gap is the driver mean's, each in its own face's
// inter-ocular units. The transfer and the expression texture then start from there, and
// the driver's mean shows as the same opening on the puppet. Only the mouth: an open eye is
// everyone's rest, and the eyes' sizes are identity.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "config/config.hpp"
#include "model/persona_model.hpp"

namespace persona {

struct RestParams {
  bool match_mouth = true;   ///< false: the paper's rest, the puppet's mean
  double min_spread = 0.01;  ///< the photos' gaps vary less than this (standard deviation,
                             ///< inter-ocular): no mode to follow, the mean is kept
  double tps_lambda = 10;    ///< smoothing of the dense offset's spline (grid px^2)

  /// [transfer] rest_mouth, rest_min_spread; the spline's smoothing is [tps] lambda.
  static RestParams from_config(const Config& cfg);
};

/// The signed inner-lip gap of 68 landmarks on a canonical grid (rows grow downwards): the
/// mean of the lower minus the upper inner lip's row at 61-67, 62-66, 63-65, in grid px.
double mouth_gap_px(const std::vector<cv::Point2f>& landmarks68);

/// The puppet's 68 fiducials on its grid with its mouth as open as the driver mean's (gap
/// over inter-ocular distance). Its mean fiducials when off, or when its photos do not vary
/// (min_spread).
std::vector<cv::Point2f> rest_fiducials(const PersonaModel& puppet, const PersonaModel& driver,
                                        const RestParams& params);

/// The dense offset of the rest on the puppet's grid (grid px along the face: x, y), a smooth
/// thin-plate spline from the mean fiducials to `rest`; empty where they coincide.
cv::Mat2f rest_offset(const PersonaModel& puppet, const std::vector<cv::Point2f>& rest,
                      double tps_lambda);

/// The puppet at the driver's rest, for the stages: where the transfer starts from (the
/// offset) and the fiducials the expression texture's targets start from.
struct PuppetRest {
  std::vector<cv::Point2f> fiducials;  ///< 68 on the puppet's grid
  cv::Mat2f offset;                    ///< empty: the mean
};
PuppetRest puppet_rest(const PersonaModel& puppet, const PersonaModel& driver,
                       const RestParams& params);

}  // namespace persona
