#include "texture/expression_texture.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "math/simd_dispatch.hpp"
#include "math/tps.hpp"

namespace persona {

TextureParams TextureParams::from_config(const Config& cfg) {
  TextureParams p;
  p.levels = static_cast<int>(cfg.integer("texture.levels", 1, 8));
  p.weights.alpha = cfg.real("texture.alpha", 0.0, 10.0);
  p.weights.beta = cfg.real("texture.beta", 0.0, 100.0);
  p.weights.tau = cfg.real("texture.tau", 0.0, 1e6);
  p.weights.sigma = cfg.real("texture.sigma", 1e-3, 1e3);
  p.top_k = static_cast<int>(cfg.integer("texture.top_k", 1, 100000));
  p.smoothing = cfg.real("texture.weight_smoothing", 0.0, 0.99);
  p.mode = cfg.choice("texture.mode", {"neutral", "expression"}) == "expression"
               ? TextureMode::expression
               : TextureMode::neutral;
  p.tps_lambda = cfg.real("tps.lambda", 0.0, 1e6);
  p.tps_step = static_cast<int>(cfg.integer("texture.tps_step", 1, 32));
  p.visibility_erode_px = static_cast<int>(cfg.integer("texture.visibility_erode_px", 0, 50));
  // The render's triangles span mesh_step grid px from their corners, all inside the mask,
  // and a bilinear lookup reads one texel further.
  p.region_margin_px = static_cast<int>(cfg.integer("render.mesh_step", 1, 8)) + 1;
  return p;
}

std::vector<cv::Point2f> target_fiducials(const std::vector<cv::Point2f>& puppet_mean,
                                          const std::vector<cv::Point2f>& driver_now,
                                          const std::vector<cv::Point2f>& driver_mean) {
  assert(puppet_mean.size() == driver_now.size() && driver_now.size() == driver_mean.size());
  std::vector<cv::Point2f> t(puppet_mean.size());
  for (size_t k = 0; k < t.size(); ++k) t[k] = puppet_mean[k] + (driver_now[k] - driver_mean[k]);
  return t;
}

namespace {

// The visibility of a photo at each pyramid level: its Gaussian pyramid (0-1), so a band
// sees the mask at the resolution the band has. The rim of what the photo saw is eroded
// first: there the face was seen at a grazing angle and its warp smears the texture.
std::vector<cv::Mat1f> visibility_pyramid(const cv::Mat1b& visible, int levels, int erode_px) {
  std::vector<cv::Mat1f> v(levels);
  cv::Mat1b eroded = visible;
  if (erode_px > 0)
    cv::erode(visible, eroded,
              cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * erode_px + 1, 2 * erode_px + 1}),
              {-1, -1}, 1, cv::BORDER_REPLICATE);
  cv::Mat1f g;
  eroded.convertTo(g, CV_32F, 1.0 / 255);
  for (int l = levels - 1; l >= 0; --l) {
    v[l] = g;
    if (l > 0) cv::pyrDown(g, g);
  }
  return v;
}

// Steps per gray level of the stored bands (a power of two: exact to undo).
constexpr float kBandSteps = 128;

// sum += k (R band_c, R) over one run: the four planes of sum (channels, then R) each n long.
PERSONA_SIMD_DISPATCH void add_photo(float k, const float* __restrict response,
                                     const std::int16_t* __restrict b0,
                                     const std::int16_t* __restrict b1,
                                     const std::int16_t* __restrict b2, float* __restrict sum,
                                     int n) {
  float* __restrict s0 = sum;
  float* __restrict s1 = sum + n;
  float* __restrict s2 = sum + 2 * n;
  float* __restrict den = sum + 3 * n;
  for (int x = 0; x < n; ++x) {
    const float t = k * response[x];
    const float tb = t * (1 / kBandSteps);
    s0[x] += tb * b0[x];
    s1[x] += tb * b1[x];
    s2[x] += tb * b2[x];
    den[x] += t;
  }
}

// Makes `m` a buffer of `size` for this call's result: a new one while a caller still holds
// the last result, so that it stays valid without a copy. The count is read atomically:
// another thread (the render of an earlier frame) may be dropping its reference.
void renew(cv::Mat3f& m, cv::Size size) {
  if (m.u && CV_XADD(&m.u->refcount, 0) > 1) m.release();
  m.create(size);
}

// The pixels of each level the blend must compute for the finest level to be exact on
// `needed`: pyrUp reads coarse pixels within 1 of half a fine pixel's position (reflected
// at the borders, which stays within that reach).
std::vector<cv::Mat1b> region_pyramid(const cv::Mat1b& needed, int levels) {
  std::vector<cv::Mat1b> r(levels);
  r[levels - 1] = needed;
  const cv::Mat square = cv::getStructuringElement(cv::MORPH_RECT, {7, 7});
  for (int l = levels - 1; l > 0; --l) {
    cv::Mat1b grown;
    cv::dilate(r[l], grown, square, {-1, -1}, 1, cv::BORDER_CONSTANT, 0);
    const cv::Size coarse((r[l].cols + 1) / 2, (r[l].rows + 1) / 2);
    r[l - 1].create(coarse);
    for (int y = 0; y < coarse.height; ++y)
      for (int x = 0; x < coarse.width; ++x) r[l - 1](y, x) = grown(2 * y, 2 * x);
  }
  return r;
}

}  // namespace

ExpressionTexture::ExpressionTexture(const PersonaModel& model, const TextureParams& params)
    : model_(model), params_(params) {
  const size_t n = model.photos.size();
  if (n == 0) throw std::runtime_error("texture: the model holds no photos");
  if (params.levels < 1) throw std::invalid_argument("texture: levels must be >= 1");
  if (params.top_k < 1) throw std::invalid_argument("texture: top_k must be >= 1");
  if (params.region_margin_px < 0)
    throw std::invalid_argument("texture: region_margin_px must be >= 0");
  const int L = params.levels;
  mean49_ = fiducials49(model.mean_fiducials);
  for (const AlignedPhoto& p : model.photos) photo49_.push_back(fiducials49(p.fiducials));

  // The region: the mask grown by the margin, every pixel without a mask; its runs per level.
  const cv::Size grid = model.photos[0].texture.size();
  cv::Mat1b needed(grid, 255);
  if (!model.mask.empty()) {
    if (model.mask.size() != grid)
      throw std::runtime_error("texture: the model's mask and photos differ in size");
    const int m = params.region_margin_px;
    cv::dilate(model.mask, needed,
               cv::getStructuringElement(cv::MORPH_RECT, {2 * m + 1, 2 * m + 1}), {-1, -1}, 1,
               cv::BORDER_CONSTANT, 0);
  }
  const std::vector<cv::Mat1b> region = region_pyramid(needed, L);
  runs_.resize(L);
  for (int l = 1; l < L; ++l)
    for (int y = 0; y < region[l].rows; ++y)
      for (int x = 0; x < region[l].cols;) {
        if (!region[l](y, x)) {
          ++x;
          continue;
        }
        const int x0 = x;
        while (x < region[l].cols && region[l](y, x)) ++x;
        runs_[l].push_back({y, x0, x});
      }
  pixels_.assign(L, 0);
  for (int l = 1; l < L; ++l)
    for (const Run& r : runs_[l]) pixels_[l] += r.x1 - r.x0;
  // Calls f(region pixel index, y, x) over level l's region, in run order.
  const auto each = [&](int l, const auto& f) {
    int p = 0;
    for (const Run& r : runs_[l])
      for (int x = r.x0; x < r.x1; ++x) f(p++, r.y, x);
  };

  bands_.resize(n);
  std::vector<std::vector<cv::Mat>> pyramids(n);
  std::vector<std::vector<cv::Mat1f>> vis(n);
  cv::parallel_for_(cv::Range(0, int(n)), [&](const cv::Range& r) {
    for (int i = r.start; i < r.end; ++i) {
      cv::Mat3f photo;
      model.photos[i].texture.convertTo(photo, CV_32F);
      // One bank per photo: its pyramid and detail responses (texture/pyramid).
      const BlendBank one = make_blend_bank({photo}, L);
      pyramids[i] = one.pyramids[0];
      vis[i] = visibility_pyramid(model.photos[i].visible, L, params.visibility_erode_px);
      bands_[i].resize(L);
      for (int l = 1; l < L; ++l) {
        cv::Mat1f response;
        if (params.weights.alpha == 1)
          response = one.responses[0][l];
        else
          cv::pow(one.responses[0][l], params.weights.alpha, response);
        const cv::Mat1f R = response.mul(vis[i][l]);
        const cv::Mat3f band = pyramids[i][l];
        Band& b = bands_[i][l];
        const int m = pixels_[l];
        b.response.resize(m);
        b.band.resize(3 * m);
        each(l, [&](int p, int y, int x) {
          b.response[p] = R(y, x);
          for (int c = 0; c < 3; ++c)
            b.band[c * m + p] = static_cast<std::int16_t>(
                std::clamp(cvRound(band(y, x)[c] * kBandSteps), -32767, 32767));
        });
      }
    }
  });

  // Sums over the collection: the uniform term of every level, the level-0 average and the
  // visibility-weighted mean band (used where no photo has any weight).
  uniform_.resize(L);
  average_band_.resize(L);
  collapsing_.resize(L);
  upsampled_.resize(L);
  for (int l = 0; l < L; ++l) {
    const cv::Size size = pyramids[0][l].size();
    cv::Mat1f vsum(size, 0.f);
    cv::Mat3f band_sum(size, cv::Vec3f(0, 0, 0)), plain(size, cv::Vec3f(0, 0, 0));
    for (size_t i = 0; i < n; ++i) {
      cv::Mat3f v3;
      cv::merge(std::vector<cv::Mat>(3, vis[i][l]), v3);
      band_sum += v3.mul(pyramids[i][l]);
      plain += pyramids[i][l];
      vsum += vis[i][l];
    }
    cv::Mat3f avg(size);
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x)
        avg(y, x) = vsum(y, x) > 1e-3f ? band_sum(y, x) / vsum(y, x) : plain(y, x) / float(n);
    average_band_[l] = avg;
    // Level 0 is the mean band (l^-beta is infinite there: the uniform term alone).
    if (l == 0) continue;
    const int m = pixels_[l];
    uniform_[l].assign(4 * m, 0.f);
    float* U = uniform_[l].data();
    for (size_t i = 0; i < n; ++i) {
      const std::vector<float>& R = bands_[i][l].response;
      const cv::Mat3f& band = pyramids[i][l];
      each(l, [&](int p, int y, int x) {
        for (int c = 0; c < 3; ++c) U[c * m + p] += R[p] * band(y, x)[c];
        U[3 * m + p] += R[p];
      });
    }
  }
  scale_.assign(L, 1.0);
}

void ExpressionTexture::blend_level(int l, const std::vector<double>& k) {
  // Level l of the collapse: the coarser levels' sum upsampled (upsampled_[l]) plus this
  // level's band. Per region pixel, (num, den) = u (S_w, S_R) + sum_top s_i (R_i band_i, R_i),
  // all scaled by scale_[l] so the largest coefficient is 1 (similarities can be 1e-30:
  // keep floats sane); the band is num / den, the mean band where no photo has any weight.
  // One run at a time, so the sums stay in the L1 cache.
  const double u = params_.weights.tau * std::pow(double(l), -params_.weights.beta);
  const float c = static_cast<float>(scale_[l]);
  std::vector<std::pair<const Band*, float>> terms;
  terms.reserve(top_.size());
  for (size_t j = 0; j < top_.size(); ++j) {
    const float kj = static_cast<float>(c * k[j]);
    if (kj != 0) terms.emplace_back(&bands_[top_[j]][l], kj);
  }
  const float cu = static_cast<float>(c * u);
  const int m = pixels_[l];
  const float* U = uniform_[l].data();
  const cv::Mat3f& up = upsampled_[l];
  cv::Mat3f& out = collapsing_[l];
  renew(out, up.size());
  // Outside the region the band is the mean band: written row-major from the last pixel
  // written (row y0, column x0) up to row y, column x.
  int y0 = 0, x0 = 0;
  const auto mean_band_to = [&](int y, int x) {
    for (; y0 <= y && y0 < up.rows; ++y0, x0 = 0) {
      const cv::Vec3f* a = average_band_[l][y0];
      const cv::Vec3f* u = up[y0];
      cv::Vec3f* o = out[y0];
      const int end = y0 == y ? x : up.cols;
      for (int i = x0; i < end; ++i) o[i] = u[i] + a[i];
      if (y0 == y) {
        x0 = x;
        return;
      }
    }
  };
  int p = 0;  // region pixel index of the run's first pixel
  for (const Run& r : runs_[l]) {
    mean_band_to(r.y, r.x0);
    const int w = r.x1 - r.x0;
    sum_.resize(4 * w);
    float* const s = sum_.data();
    for (int q = 0; q < 4; ++q)
      for (int x = 0; x < w; ++x) s[q * w + x] = cu * U[q * m + p + x];
    for (const auto& [b, kj] : terms) {
      const std::int16_t* band = b->band.data() + p;
      add_photo(kj, b->response.data() + p, band, band + m, band + 2 * m, s, w);
    }
    const cv::Vec3f* a = average_band_[l][r.y] + r.x0;
    const cv::Vec3f* u = up[r.y] + r.x0;
    cv::Vec3f* o = out[r.y] + r.x0;
    for (int x = 0; x < w; ++x) {
      const float den = s[3 * w + x];
      if (den > 1e-30f) {
        const float inv = 1 / den;
        o[x] = u[x] + cv::Vec3f(s[x] * inv, s[w + x] * inv, s[2 * w + x] * inv);
      } else {
        o[x] = u[x] + a[x];
      }
    }
    p += w;
    x0 = r.x1;
  }
  mean_band_to(up.rows, 0);
}

const cv::Mat3f& ExpressionTexture::synthesize(const std::vector<cv::Point2f>& target49) {
  if (target49.size() != mean49_.size())
    throw std::invalid_argument("texture: " + std::to_string(target49.size()) +
                                " target fiducials, expected " + std::to_string(mean49_.size()));
  const size_t n = bands_.size();
  const std::vector<double> s = expression_similarity(photo49_, target49, params_.weights.sigma);
  // Temporal smoothing of the weights (paper §7): the similarity is their only
  // frame-dependent factor.
  if (smoothed_.size() != n) {
    smoothed_ = s;
  } else {
    for (size_t i = 0; i < n; ++i)
      smoothed_[i] = params_.smoothing * smoothed_[i] + (1 - params_.smoothing) * s[i];
  }
  const size_t K = std::min<size_t>(params_.top_k, n);
  top_.resize(n);
  std::iota(top_.begin(), top_.end(), 0);
  std::partial_sort(top_.begin(), top_.begin() + K, top_.end(),
                    [&](int a, int b) { return smoothed_[a] > smoothed_[b]; });
  top_.resize(K);
  std::vector<double> k(K);
  for (size_t j = 0; j < K; ++j) k[j] = smoothed_[top_[j]];

  const int L = params_.levels;
  for (int l = 1; l < L; ++l) {
    const double u = params_.weights.tau * std::pow(double(l), -params_.weights.beta);
    const double top = std::max(u, k.empty() ? 0.0 : k[0]);
    scale_[l] = top > 0 ? 1 / top : 1;
  }
  // collapse_pyramid, each level blended straight into the sum, in buffers kept across
  // frames.
  const cv::Mat3f* img = &average_band_[0];
  for (int l = 1; l < L; ++l) {
    cv::pyrUp(*img, upsampled_[l], average_band_[l].size());
    blend_level(l, k);
    img = &collapsing_[l];
  }
  const cv::Mat3f& collapsed = *img;
  if (params_.mode == TextureMode::neutral) return collapsed;
  // Expression mode: E(y) = T(psi(y)) with psi the smooth TPS taking the target fiducials
  // to the mean ones: the blend, which lives on the mean shape, moved to the target.
  const cv::Mat2f map =
      ThinPlateSpline(target49, mean49_, params_.tps_lambda).map(collapsed.size());
  renew(warped_, collapsed.size());
  cv::remap(collapsed, warped_, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return warped_;
}

cv::Mat1f ExpressionTexture::weight(int photo, int level) const {
  assert(photo >= 0 && photo < photos() && level >= 0 && level < params_.levels);
  const cv::Size size = average_band_[level].size();
  if (level == 0) {
    // Uniform over the photos that saw each pixel.
    cv::Mat1f sum(size, 0.f), mine;
    for (int i = 0; i < photos(); ++i) {
      const auto v = visibility_pyramid(model_.photos[i].visible, params_.levels,
                                        params_.visibility_erode_px)[0];
      sum += v;
      if (i == photo) mine = v;
    }
    cv::Mat1f w;
    cv::divide(mine, cv::max(sum, 1e-6f), w);
    return w;
  }
  const double u = params_.weights.tau * std::pow(double(level), -params_.weights.beta);
  const float c = static_cast<float>(scale_[level]);
  double mine = u;
  for (size_t j = 0; j < top_.size(); ++j)
    if (top_[j] == photo) mine += smoothed_[photo];
  cv::Mat1f w(size, 0.f);
  const int m = pixels_[level];
  size_t p = 0;
  for (const Run& r : runs_[level])
    for (int x = r.x0; x < r.x1; ++x, ++p) {
      float den = static_cast<float>(c * u) * uniform_[level][3 * m + p];
      for (size_t j = 0; j < top_.size(); ++j)
        den += static_cast<float>(c * smoothed_[top_[j]]) * bands_[top_[j]][level].response[p];
      w(r.y, x) =
          static_cast<float>(c * mine) * bands_[photo][level].response[p] / std::max(den, 1e-30f);
    }
  return w;
}

}  // namespace persona
