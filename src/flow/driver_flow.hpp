// The driver's 3-D flow (DESIGN §4.4, the role of the paper's [21]): how the driver's face
// in this frame departs from its mean shape. The frame is frontalized onto the driver's grid
// with its mean depth and pose, projected onto the driver's rank-4 appearance subspace (the
// mean expression under this frame's light), and the 2-D flow from that projection to the
// frontalized frame, initialised with the TPS of the fiducial displacements, is lifted to a
// 3-D translation field on the driver's mean mesh.
#pragma once

#include <opencv2/core.hpp>

#include "config/config.hpp"
#include "face/frontalize.hpp"
#include "flow/variational_refinement.hpp"
#include "math/tps.hpp"
#include "model/persona_model.hpp"

namespace persona {

struct DriverFlowParams {
  int level = 1;                   ///< the flow is computed on the grid downsampled 2^level times
  double alpha = 20;               ///< smoothness weight of the variational flow
  double delta = 10;               ///< its brightness-constancy weight
  double gamma = 10;               ///< its gradient-constancy weight
  int fixed_point_iterations = 5;  ///< its outer (linearisation) iterations
  int sor_iterations = 5;          ///< its inner SOR iterations per outer one
  double max_refinement_px = 1;    ///< how far the dense flow may depart from the fiducials' TPS
  double mouth_margin_px = 3;      ///< the lips, grown by this (grid px): the TPS alone
  double tps_lambda = 10;          ///< the initialising TPS's smoothing (math/tps.hpp)
  int tps_step = 4;                ///< the TPS is evaluated exactly every tps_step grid px
  FrontalizeParams frontalize;

  static DriverFlowParams from_config(const Config& cfg);
};

/// The frontalized frame projected onto a model's appearance subspace, fitted on the visible
/// face pixels only (least squares): the model's mean expression under the frame's light.
/// `simd`: the AVX2 sums where the CPU has them (off: the generic loop, for tests).
cv::Mat1f relight(const cv::Mat1f& frontal, const cv::Mat1b& visible, const PersonaModel& model,
                  bool simd = true);

/// 3-D translation field of a grid flow on a mean shape: the surface point at x + w(x)
/// minus the one at x (cm). `simd`: eight pixels at a time where the CPU has AVX2 (off: the
/// generic loop, for tests; the two agree to the bit).
cv::Mat3f lift_flow(const cv::Mat2f& flow, const cv::Mat1f& depth, const CanonicalGrid& grid,
                    bool simd = true);

/// The dense flow kept within `max_px` of the initial flow, and faded to it outside the face:
/// flow = init + weight (flow - init), the departure capped in length and zero where the
/// frame did not see the face (only the fiducials know there). `simd` as lift_flow's.
void limit_refinement(cv::Mat2f& flow, const cv::Mat2f& init, const cv::Mat1b& visible,
                      const cv::Mat1f& weight, float max_px, bool simd = true);

/// The flow on a grid of even size halved: the mean of each 2 x 2 block, in the half grid's
/// pixels (cv::resize's INTER_AREA then a scaling by 1/2, in one pass).
void halve_flow(const cv::Mat2f& flow, cv::Mat2f& half);

/// A half grid's flow back on the whole grid: bilinear between the half grid's pixel centres
/// (a whole pixel is a quarter or three quarters of the way between two; the border
/// repeats), in the grid's pixels (cv::resize's INTER_LINEAR then a scaling by 2, in one pass).
void double_flow(const cv::Mat2f& half, cv::Mat2f& flow);

class DriverFlow {
 public:
  explicit DriverFlow(const PersonaModel& driver, const DriverFlowParams& params);

  struct Result {
    cv::Mat1f frontal;     ///< the frame on the driver's grid (gray)
    cv::Mat1b visible;     ///< where the frame saw the face
    cv::Mat1f projection;  ///< its relit mean expression
    cv::Mat2f flow;        ///< projection(x) ~ frontal(x + flow(x)), grid px
    cv::Mat3f delta;  ///< the 3-D translation field on the driver's mean mesh, cm (new each frame)
    std::vector<cv::Point2f> fiducials;  ///< the frame's 49 fiducials on the grid
  };

  /// One frame (BGR) with its 68 landmarks, pose and camera.
  const Result& process(const cv::Mat& frame, const std::vector<cv::Point2f>& landmarks,
                        const Pose& pose, const Camera& camera);

  /// The grid flow alone, from a frontalized frame and an initial flow (also sets the
  /// result's projection).
  cv::Mat2f flow(const cv::Mat1f& frontal, const cv::Mat1b& visible, const cv::Mat2f& init);

 private:
  const PersonaModel& driver_;
  DriverFlowParams params_;
  FrontalizationShape shape_;
  // The initial flow's TPS starts from the driver's mean fiducials every frame: its system is
  // factorised and its radial basis tabulated at the grid's nodes once.
  TpsSystem tps_;
  TpsNodes tps_nodes_;
  VariationalRefinement refine_;
  cv::Mat1f weight_;  // the face mask, feathered: flow is trusted inside the face
  // Per-frame buffers, kept so a frame allocates none of them.
  cv::Mat2f map_;
  cv::Mat warped_;
  cv::Mat1b gray8_, from8_, to8_, from_small_, to_small_;
  cv::Mat2f flow_small_, init_small_;
  Result result_;
};

}  // namespace persona
