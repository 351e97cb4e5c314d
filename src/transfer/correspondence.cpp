#include "transfer/correspondence.hpp"

#include <stdexcept>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "flow/driver_flow.hpp"

namespace persona {

GridCorrespondence grid_correspondence(const PersonaModel& driver, const PersonaModel& puppet,
                                       const CorrespondenceParams& params) {
  if (driver.grid.size() != puppet.grid.size())
    throw std::runtime_error(
        "the driver and puppet models are on different canonical grids (" +
        std::to_string(driver.grid.width) + "x" + std::to_string(driver.grid.height) + " and " +
        std::to_string(puppet.grid.width) + "x" + std::to_string(puppet.grid.height) + ")");
  cv::Mat1b g8;
  cv::cvtColor(puppet.average_dense, g8, cv::COLOR_BGR2GRAY);
  cv::Mat1f puppet_avg;
  g8.convertTo(puppet_avg, CV_32F);
  const cv::Mat1f as_driver = relight(puppet_avg, puppet.mask & driver.mask, driver);

  cv::Mat1b a, b;
  as_driver.convertTo(a, CV_8U);
  puppet_avg.convertTo(b, CV_8U);
  auto dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  dis->setVariationalRefinementAlpha(static_cast<float>(params.alpha));
  cv::Mat2f forward, backward;
  dis->calc(a, b, forward);   // as_driver(x) ~ puppet(x + forward(x)): driver -> puppet
  dis->calc(b, a, backward);  // puppet(x') ~ as_driver(x' + backward(x')): puppet -> driver

  GridCorrespondence c = GridCorrespondence::identity(driver.grid.size());
  c.driver_to_puppet += forward;
  c.puppet_to_driver += backward;
  return c;
}

}  // namespace persona
