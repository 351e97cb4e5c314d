#include "eval/baseline.hpp"

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "math/tps.hpp"

namespace persona::eval {

cv::Mat3b baseline_texture(const cv::Mat3b& average, const std::vector<cv::Point2f>& mean68,
                           const std::vector<cv::Point2f>& target68, double lambda) {
  // Backward map: each target-layout pixel samples the average where the spline sends it.
  const ThinPlateSpline tps(fiducials49(target68), fiducials49(mean68), lambda);
  cv::Mat3b out;
  cv::remap(average, out, tps.map(average.size()), cv::noArray(), cv::INTER_LINEAR,
            cv::BORDER_REPLICATE);
  return out;
}

}  // namespace persona::eval
