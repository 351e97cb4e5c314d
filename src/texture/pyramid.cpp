#include "texture/pyramid.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <opencv2/imgproc.hpp>

namespace persona {

namespace {

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("pyramid: " + what);
}

void check_photos(const std::vector<cv::Mat>& photos) {
  if (photos.empty()) bad("no photos to blend");
  for (size_t i = 0; i < photos.size(); ++i) {
    if (photos[i].depth() != CV_32F || photos[i].empty())
      bad("photo " + std::to_string(i) + " is not a float image");
    if (photos[i].size() != photos[0].size() || photos[i].type() != photos[0].type())
      bad("photo " + std::to_string(i) + " differs in size or channels from photo 0");
  }
}

// Detail confidence of a band: mean |value| over the channels, smoothed over ~3 px so a
// band's zero crossings (where |L| = 0 inside a detailed region) do not switch photos off.
cv::Mat1f response(const cv::Mat& band) {
  cv::Mat1f r(band.size());
  const int c = band.channels();
  for (int y = 0; y < band.rows; ++y) {
    const float* b = band.ptr<float>(y);
    float* o = r[y];
    if (c == 1)
      for (int x = 0; x < band.cols; ++x) o[x] = std::abs(b[x]);
    else
      for (int x = 0; x < band.cols; ++x) {
        float sum = 0;
        for (int k = 0; k < c; ++k) sum += std::abs(b[c * x + k]);
        o[x] = sum / c;
      }
  }
  cv::Mat1f out;
  cv::GaussianBlur(r, out, {5, 5}, 1.0, 1.0, cv::BORDER_REPLICATE);
  return out;
}

// Un-normalised eq. 3 weights of one level into w (per photo); returns their sum map.
cv::Mat1f raw_weights(const BlendBank& bank, int level, const std::vector<double>& sim,
                      const ExpressionWeightParams& p, std::vector<cv::Mat1f>& w) {
  const size_t n = bank.pyramids.size();
  const cv::Size size = bank.pyramids[0][level].size();
  w.assign(n, cv::Mat1f());
  cv::Mat1f sum(size, 0.f);
  const double uniform = p.tau * std::pow(double(level), -p.beta);
  for (size_t i = 0; i < n; ++i) {
    const float k = static_cast<float>(sim[i] + uniform);
    const cv::Mat1f& L = bank.responses[i][level];
    w[i].create(size);
    for (int y = 0; y < size.height; ++y) {
      const float* l = L.ptr<float>(y);
      float* o = w[i].ptr<float>(y);
      float* s = sum.ptr<float>(y);
      if (p.alpha == 1)
        for (int x = 0; x < size.width; ++x) o[x] = k * l[x], s[x] += o[x];
      else
        for (int x = 0; x < size.width; ++x)
          o[x] = k * std::pow(l[x], float(p.alpha)), s[x] += o[x];
    }
  }
  return sum;
}

void check_similarity(const BlendBank& bank, const std::vector<double>& sim) {
  if (bank.pyramids.empty()) bad("empty blend bank");
  if (sim.size() != bank.pyramids.size())
    bad(std::to_string(sim.size()) + " similarities for " + std::to_string(bank.pyramids.size()) +
        " photos");
}

}  // namespace

std::vector<cv::Mat> laplacian_pyramid(const cv::Mat& image, int levels) {
  if (image.empty() || image.depth() != CV_32F) bad("laplacian_pyramid needs a float image");
  if (levels < 1) bad("levels must be >= 1, got " + std::to_string(levels));
  if ((std::min(image.cols, image.rows) >> (levels - 1)) < 1)
    bad(std::to_string(levels) + " levels do not fit a " + std::to_string(image.cols) + "x" +
        std::to_string(image.rows) + " image");
  std::vector<cv::Mat> out(levels);
  cv::Mat g = image, down, up;
  for (int k = levels - 1; k > 0; --k) {  // finest band first, stored at the end
    cv::pyrDown(g, down);
    cv::pyrUp(down, up, g.size());
    out[k] = g - up;
    g = down;
  }
  out[0] = g.clone();
  return out;
}

cv::Mat collapse_pyramid(const std::vector<cv::Mat>& pyramid) {
  if (pyramid.empty()) bad("collapse of an empty pyramid");
  cv::Mat img = pyramid[0].clone(), up;
  for (size_t k = 1; k < pyramid.size(); ++k) {
    cv::pyrUp(img, up, pyramid[k].size());
    img = up + pyramid[k];
  }
  return img;
}

std::vector<double> expression_similarity(const std::vector<std::vector<cv::Point2f>>& fiducials,
                                          const std::vector<cv::Point2f>& target, double sigma) {
  if (!(sigma > 0)) bad("sigma must be > 0");
  std::vector<double> s(fiducials.size());
  for (size_t i = 0; i < fiducials.size(); ++i) {
    if (fiducials[i].size() != target.size())
      bad("photo " + std::to_string(i) + " has " + std::to_string(fiducials[i].size()) +
          " fiducials, the target " + std::to_string(target.size()));
    double d2 = 0;
    for (size_t k = 0; k < target.size(); ++k) {
      const cv::Point2f d = fiducials[i][k] - target[k];
      d2 += double(d.x) * d.x + double(d.y) * d.y;
    }
    s[i] = std::exp(-d2 / (2 * sigma * sigma));
  }
  return s;
}

BlendBank make_blend_bank(const std::vector<cv::Mat>& photos, int levels) {
  check_photos(photos);
  BlendBank b;
  b.levels = levels;
  b.pyramids.resize(photos.size());
  b.responses.resize(photos.size());
  cv::parallel_for_(cv::Range(0, int(photos.size())), [&](const cv::Range& r) {
    for (int i = r.start; i < r.end; ++i) {
      b.pyramids[i] = laplacian_pyramid(photos[i], levels);
      b.responses[i].resize(levels);
      for (int l = 1; l < levels; ++l) b.responses[i][l] = response(b.pyramids[i][l]);
    }
  });
  return b;
}

std::vector<cv::Mat1f> level_weights(const BlendBank& bank, int level,
                                     const std::vector<double>& similarity,
                                     const ExpressionWeightParams& params) {
  check_similarity(bank, similarity);
  if (level < 0 || level >= bank.levels) bad("level " + std::to_string(level) + " out of range");
  const size_t n = bank.pyramids.size();
  const cv::Size size = bank.pyramids[0][level].size();
  std::vector<cv::Mat1f> w;
  if (level == 0) {
    w.assign(n, cv::Mat1f());
    for (auto& m : w) m = cv::Mat1f(size, float(1.0 / n));
    return w;
  }
  const cv::Mat1f sum = raw_weights(bank, level, similarity, params, w);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const float s = sum(y, x);
      for (size_t i = 0; i < n; ++i) w[i](y, x) = s > 0 ? w[i](y, x) / s : float(1.0 / n);
    }
  return w;
}

cv::Mat blend_multiscale(const BlendBank& bank, const std::vector<double>& similarity,
                         const ExpressionWeightParams& params) {
  check_similarity(bank, similarity);
  const size_t n = bank.pyramids.size();
  std::vector<cv::Mat> out(bank.levels);
  // Level 0: the plain average.
  out[0] = cv::Mat::zeros(bank.pyramids[0][0].size(), bank.pyramids[0][0].type());
  for (size_t i = 0; i < n; ++i) out[0] += bank.pyramids[i][0];
  out[0] /= double(n);
  std::vector<cv::Mat1f> w;
  for (int l = 1; l < bank.levels; ++l) {
    // One pass: accumulate sum_i W^i band^i and divide by sum_i W^i (no normalised copies).
    const cv::Mat1f sum = raw_weights(bank, l, similarity, params, w);
    const cv::Mat& ref = bank.pyramids[0][l];
    const int ch = ref.channels(), cols = ref.cols;
    cv::Mat acc = cv::Mat::zeros(ref.size(), ref.type()), plain = acc.clone();
    for (int y = 0; y < ref.rows; ++y) {
      float* a = acc.ptr<float>(y);
      float* u = plain.ptr<float>(y);
      for (size_t i = 0; i < n; ++i) {
        const float* b = bank.pyramids[i][l].ptr<float>(y);
        const float* wi = w[i].ptr<float>(y);
        for (int x = 0; x < cols; ++x)
          for (int c = 0; c < ch; ++c)
            a[x * ch + c] += wi[x] * b[x * ch + c], u[x * ch + c] += b[x * ch + c];
      }
      const float* s = sum.ptr<float>(y);
      for (int x = 0; x < cols; ++x)
        for (int c = 0; c < ch; ++c)
          a[x * ch + c] = s[x] > 0 ? a[x * ch + c] / s[x] : u[x * ch + c] / float(n);
    }
    out[l] = acc;
  }
  return collapse_pyramid(out);
}

cv::Mat blend_multiscale(const std::vector<cv::Mat>& photos,
                         const std::vector<std::vector<cv::Point2f>>& fiducials,
                         const std::vector<cv::Point2f>& target, int levels,
                         const ExpressionWeightParams& params) {
  if (fiducials.size() != photos.size())
    bad(std::to_string(fiducials.size()) + " fiducial sets for " + std::to_string(photos.size()) +
        " photos");
  return blend_multiscale(make_blend_bank(photos, levels),
                          expression_similarity(fiducials, target, params.sigma), params);
}

cv::Mat blend_single_scale(const std::vector<cv::Mat>& photos,
                           const std::vector<std::vector<cv::Point2f>>& fiducials,
                           const std::vector<cv::Point2f>& target,
                           const ExpressionWeightParams& params) {
  check_photos(photos);
  if (fiducials.size() != photos.size()) bad("one fiducial set per photo expected");
  const auto sim = expression_similarity(fiducials, target, params.sigma);
  cv::Mat acc = cv::Mat::zeros(photos[0].size(), photos[0].type());
  cv::Mat1f sum(photos[0].size(), 0.f);
  for (size_t i = 0; i < photos.size(); ++i) {
    cv::Mat lap;
    cv::Laplacian(photos[i], lap, CV_32F, 1, 1, 0, cv::BORDER_REPLICATE);
    cv::Mat1f L = response(lap), w;
    cv::pow(L, params.alpha, w);
    w *= sim[i];
    sum += w;
    cv::Mat wc;
    cv::merge(std::vector<cv::Mat>(photos[i].channels(), w), wc);
    acc += wc.mul(photos[i]);
  }
  cv::Mat sc;
  cv::merge(std::vector<cv::Mat>(photos[0].channels(), cv::Mat(cv::max(sum, 1e-30f))), sc);
  return acc / sc;
}

}  // namespace persona
