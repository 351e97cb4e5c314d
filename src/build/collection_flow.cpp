#include "build/collection_flow.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <tbb/parallel_for.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/optflow.hpp>
#include <opencv2/video/tracking.hpp>

#include "geometry/warp.hpp"
#include "math/low_rank.hpp"
#include "model/persona_model.hpp"

namespace persona {
namespace {

cv::Mat2f dense_flow(const cv::Mat1b& from, const cv::Mat1b& to, const CollectionFlowParams& p) {
  cv::Mat flow;
  if (p.method == "deepflow") {
    cv::optflow::createOptFlow_DeepFlow()->calc(from, to, flow);
  } else {
    auto dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
    dis->setVariationalRefinementAlpha(static_cast<float>(p.alpha));
    dis->calc(from, to, flow);
  }
  return flow;
}

}  // namespace

CollectionFlowParams CollectionFlowParams::from_config(const Config& cfg) {
  CollectionFlowParams p;
  p.rank = static_cast<int>(cfg.integer("collection_flow.rank", 1, kMaxAppearanceRank));
  p.iterations = static_cast<int>(cfg.integer("collection_flow.iterations", 0, 10));
  p.method = cfg.choice("collection_flow.method", {"dis", "deepflow"});
  p.alpha = cfg.real("collection_flow.alpha", 0.0, 1000.0);
  p.max_flow_px = cfg.real("collection_flow.max_flow_px", 0.0, 100.0);
  return p;
}

cv::Mat2f compose_displacement(const cv::Mat2f& f, const cv::Mat2f& D) {
  cv::Mat2f moved;
  cv::remap(D, moved, map_from_displacement(f), cv::noArray(), cv::INTER_LINEAR,
            cv::BORDER_REPLICATE);
  return moved + f;
}

void warp_flow_photo(const FlowPhoto& p, cv::Mat1f& image, cv::Mat1b& valid) {
  // Fresh destinations: remap into a header sharing the source's data would overwrite it.
  cv::Mat2f map;
  cv::Mat1b base_valid;
  if (p.displacement.empty()) {
    map = p.base_map;
    base_valid = p.base_valid;
  } else {
    const cv::Mat2f shift = map_from_displacement(p.displacement);
    cv::remap(p.base_map, map, shift, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::remap(p.base_valid, base_valid, shift, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
              0);
  }
  cv::remap(p.source, image, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  valid = base_valid > 254;
}

void collection_flow(std::vector<FlowPhoto>& photos, const cv::Mat1b& mask,
                     const CollectionFlowParams& params) {
  const int n = static_cast<int>(photos.size());
  if (n <= params.rank)
    throw std::invalid_argument("collection_flow: " + std::to_string(n) +
                                " photos cannot span a rank-" + std::to_string(params.rank) +
                                " subspace");
  const cv::Size size = mask.size();
  std::vector<cv::Point> pixels;
  cv::findNonZero(mask, pixels);
  const int p = static_cast<int>(pixels.size());
  // The flow is trusted inside the face and fades to zero outside it.
  cv::Mat1f weight;
  mask.convertTo(weight, CV_32F, 1.0 / 255);
  cv::GaussianBlur(weight, weight, cv::Size(0, 0), 3.0);

  for (auto& ph : photos)
    if (ph.displacement.empty()) ph.displacement = cv::Mat2f::zeros(size);

  std::vector<cv::Mat1f> images(n);
  std::vector<cv::Mat1b> valid(n);
  for (int it = 0; it < params.iterations; ++it) {
    tbb::parallel_for(0, n, [&](int i) { warp_flow_photo(photos[i], images[i], valid[i]); });

    // The stack over the face; pixels a photo did not see take the mean of those that did.
    Eigen::MatrixXf M(n, p);
    std::vector<double> sum(p, 0.0);
    std::vector<int> count(p, 0);
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < p; ++k)
        if (valid[i](pixels[k])) sum[k] += images[i](pixels[k]), ++count[k];
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < p; ++k)
        M(i, k) = valid[i](pixels[k]) ? images[i](pixels[k])
                                      : static_cast<float>(count[k] ? sum[k] / count[k] : 128.0);
    const Eigen::MatrixXf projected = project(low_rank_subspace(M, params.rank), M);

    tbb::parallel_for(0, n, [&](int i) {
      const cv::Mat1f& image = images[i];
      // Outside the face the projection is the photo itself, so the flow sees no edge there.
      cv::Mat1f proj = image.clone();
      for (int k = 0; k < p; ++k) proj(pixels[k]) = projected(i, k);
      cv::Mat1b from, to;
      proj.convertTo(from, CV_8U);
      image.convertTo(to, CV_8U);
      // Flow from the projection to the photo: photo(x + f(x)) ~ projection(x).
      cv::Mat2f f = dense_flow(from, to, params);
      const float cap = static_cast<float>(params.max_flow_px);
      for (int y = 0; y < size.height; ++y)
        for (int x = 0; x < size.width; ++x) {
          cv::Vec2f& v = f(y, x);
          const float len = std::sqrt(v.dot(v));
          if (len > cap) v *= cap / len;
          v *= weight(y, x);
        }
      photos[i].displacement = compose_displacement(f, photos[i].displacement);
    });
  }
}

}  // namespace persona
