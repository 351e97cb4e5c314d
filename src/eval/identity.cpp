#include "eval/identity.hpp"

#include <cassert>
#include <limits>
#include <stdexcept>

#include <opencv2/face/predict_collector.hpp>
#include <opencv2/imgproc.hpp>

namespace persona::eval {
namespace {
constexpr int kPuppet = 0, kDriver = 1;
}

IdentityParams IdentityParams::from_config(const Config& cfg) {
  IdentityParams p;
  p.width = static_cast<int>(cfg.integer("eval.identity_width", 24, 400));
  p.radius = static_cast<int>(cfg.integer("eval.lbph_radius", 1, 8));
  p.neighbours = static_cast<int>(cfg.integer("eval.lbph_neighbours", 4, 16));
  p.cells = static_cast<int>(cfg.integer("eval.lbph_cells", 1, 32));
  return p;
}

cv::Mat1b identity_image(const cv::Mat3b& texture, const cv::Mat1b& visible,
                         const cv::Mat1b& face_mask, const IdentityParams& params) {
  assert(texture.size() == visible.size() && texture.size() == face_mask.size());
  cv::Mat1b gray, seen;
  cv::cvtColor(texture, gray, cv::COLOR_BGR2GRAY);
  cv::bitwise_and(visible, face_mask, seen);
  const cv::Scalar fill = cv::countNonZero(seen) ? cv::mean(gray, seen) : cv::Scalar(128);
  gray.setTo(fill, ~seen);
  const cv::Rect box = cv::boundingRect(face_mask);
  const int height = cvRound(static_cast<double>(params.width) * box.height / box.width);
  cv::Mat1b out;
  cv::resize(gray(box), out, {params.width, height}, 0, 0, cv::INTER_AREA);
  cv::equalizeHist(out, out);
  return out;
}

IdentityRecogniser::IdentityRecogniser(const std::vector<cv::Mat1b>& puppet,
                                       const std::vector<cv::Mat1b>& driver,
                                       const IdentityParams& params) {
  if (puppet.empty() || driver.empty())
    throw std::invalid_argument(
        "identity: the recogniser needs faces of both the puppet and the driver");
  std::vector<cv::Mat> images;
  std::vector<int> labels;
  for (const auto& m : puppet) images.push_back(m), labels.push_back(kPuppet);
  for (const auto& m : driver) images.push_back(m), labels.push_back(kDriver);
  lbph_ = cv::face::LBPHFaceRecognizer::create(params.radius, params.neighbours, params.cells,
                                               params.cells);
  lbph_->train(images, labels);
}

IdentityScore IdentityRecogniser::score(const cv::Mat1b& image) const {
  const auto collector = cv::face::StandardCollector::create();
  lbph_->predict(image, collector);
  IdentityScore s;
  s.puppet = s.driver = std::numeric_limits<double>::infinity();
  for (const auto& [label, d] : collector->getResultsMap())
    (label == kPuppet ? s.puppet : s.driver) = d;
  return s;
}

}  // namespace persona::eval
