#include "texture/expression_texture.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include <opencv2/imgproc.hpp>

#include "face/landmarks.hpp"
#include "geometry/bilinear.hpp"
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
  p.mouth_feather_px = cfg.real("texture.mouth_feather_px", 0.1, 20.0);
  p.visibility_erode_px = static_cast<int>(cfg.integer("texture.visibility_erode_px", 0, 50));
  // The render's triangles span mesh_step grid px from their corners, all inside the mask,
  // and a bilinear lookup reads one texel further.
  p.region_margin_px = static_cast<int>(cfg.integer("render.mesh_step", 1, 8)) + 1;
  p.light_sigma = cfg.real("texture.light_sigma", 0.0, 10.0);
  p.light_fit = LightFitParams::from_config(cfg);
  p.interior.photos = static_cast<int>(cfg.integer("texture.interior_photos", 1, 100));
  p.interior.sigma = cfg.real("texture.interior_sigma", 1e-3, 1.0);
  p.interior.below_weight = cfg.real("texture.interior_below_weight", 1.0, 100.0);
  p.interior.smoothing = p.smoothing;
  p.interior.tps_lambda = p.tps_lambda;
  // The render draws the interior's triangles within a mesh step of the inner lips, their
  // corners another step away.
  p.interior.margin_px = 2 * static_cast<int>(cfg.integer("render.mesh_step", 1, 8)) + 2;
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

// The rim of what a photo saw, left out: there the face was seen at a grazing angle and
// its warp smears the texture.
cv::Mat1b erode_rim(const cv::Mat1b& visible, int erode_px) {
  if (erode_px <= 0) return visible;
  cv::Mat1b eroded;
  cv::erode(visible, eroded,
            cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * erode_px + 1, 2 * erode_px + 1}),
            {-1, -1}, 1, cv::BORDER_REPLICATE);
  return eroded;
}

// A visibility (0-1) at each pyramid level: its Gaussian pyramid, so a band sees the mask
// at the resolution the band has.
std::vector<cv::Mat1f> gaussian_levels(const cv::Mat1f& g, int levels) {
  std::vector<cv::Mat> finest_first;
  cv::buildPyramid(g, finest_first, levels - 1);
  return {finest_first.rbegin(), finest_first.rend()};
}

// The visibility pyramid of a photo, its rim eroded first (erode_rim).
std::vector<cv::Mat1f> visibility_pyramid(const cv::Mat1b& visible, int levels, int erode_px) {
  cv::Mat1f g;
  erode_rim(visible, erode_px).convertTo(g, CV_32F, 1.0 / 255);
  return gaussian_levels(g, levels);
}

// The detail factor (L^i)^alpha of eq. 3, from a band's response L^i.
cv::Mat1f detail_weight(const cv::Mat1f& response, double alpha) {
  if (alpha == 1) return response;
  cv::Mat1f out;
  cv::pow(response, alpha, out);
  return out;
}

// Photo i seen from the target grid in one resampling: at target pixel y, its frontalized
// image (BGR) and visibility (the fourth channel, 0-1) at to_frontal(to_mean(y)). The
// composed map is smooth, so it is composed on a lattice of every other pixel (`to_mean`
// sampled where cv::resize's linear upsampling reads it, see move_to_target) and upsampled.
void sample_frontal(const cv::Mat_<cv::Vec4b>& frontal, const cv::Mat2f& to_frontal,
                    const cv::Mat2f& to_mean_coarse, cv::Mat3f& photo, cv::Mat1f& visible) {
  const cv::Size size = to_frontal.size();
  cv::Mat2f coarse, map;
  cv::remap(to_frontal, coarse, to_mean_coarse, cv::noArray(), cv::INTER_LINEAR,
            cv::BORDER_REPLICATE);
  cv::resize(coarse, map, size, 0, 0, cv::INTER_LINEAR);
  cv::Mat fixed, fraction;
  cv::convertMaps(map, cv::noArray(), fixed, fraction, CV_16SC2);
  cv::Mat_<cv::Vec4b> sampled;
  cv::remap(frontal, sampled, fixed, fraction, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  photo.create(size);
  visible.create(size);
  for (int y = 0; y < size.height; ++y) {
    const cv::Vec4b* in = sampled[y];
    cv::Vec3f* out = photo[y];
    float* vis = visible[y];
    for (int x = 0; x < size.width; ++x) {
      out[x] = {float(in[x][0]), float(in[x][1]), float(in[x][2])};
      vis[x] = in[x][3] * (1 / 255.f);
    }
  }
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
  const bool expression = params.mode == TextureMode::expression;
  const cv::Size grid = model.photos[0].texture.size();
  if (expression)
    for (const AlignedPhoto& p : model.photos)
      if (p.frontal.size() != grid || p.frontal_visible.size() != grid || p.flow.size() != grid)
        throw std::runtime_error(
            "texture: the expression mode needs the model's frontalized photos, which models "
            "of format 1 lack; rebuild the model with this persona");
  // The builder's TPS smoothing, which the photos' alignment maps must repeat.
  const double build_lambda =
      !expression || model.params.empty()
          ? params.tps_lambda
          : Config::from_string(model.params, "the model's parameters").real("tps.lambda", 0, 1e9);
  const int L = params.levels;
  mean49_ = fiducials49(model.mean_fiducials);
  for (const AlignedPhoto& p : model.photos) photo49_.push_back(fiducials49(p.fiducials));
  if (params.light_sigma < 0) throw std::invalid_argument("texture: light_sigma must be >= 0");
  if (params.light_sigma > 0) {
    const cv::Mat1f albedo = light_albedo(model, params.light_fit);
    if (albedo.size() != grid || model.mean_depth.size() != grid)
      throw std::runtime_error("texture: light_sigma needs the model's albedo and mean shape");
    const cv::Mat3f normals = lighting_normals(model.mean_depth, model.grid, params.light_fit);
    for (const AlignedPhoto& p : model.photos) {
      cv::Mat1b seen = p.visible.clone();
      if (!model.mask.empty()) seen &= model.mask;
      photo_light_.push_back(
          estimate_light(luma(p.texture), seen, albedo, normals, params.light_fit));
    }
  }

  // The region: the mask grown by the margin, every pixel without a mask; its runs per level.
  // The expression mode's texture coordinates move with the expression, anywhere on the
  // grid: there the region is all of it.
  if (!model.mask.empty() && model.mask.size() != grid)
    throw std::runtime_error("texture: the model's mask and photos differ in size");
  cv::Mat1b needed(grid, 255);
  if (!model.mask.empty() && !expression) {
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

  // Per photo: its pyramid, R = L^alpha x visibility and (neutral mode) its bands over the
  // region; in the expression mode its alignment map into the frontalized image. A batch
  // of photos at a time, its pyramids added to the collection's sums (below) in photo order
  // and then dropped: the sums are the same whatever the threads, and the bank's start-up
  // memory does not grow with the collection.
  if (!expression) bands_.resize(n);
  if (expression) {
    to_frontal_.resize(n);
    frontal_.resize(n);
  }
  std::vector<cv::Size> sizes(L);
  sizes[L - 1] = grid;
  for (int l = L - 1; l > 0; --l)
    sizes[l - 1] = {(sizes[l].width + 1) / 2, (sizes[l].height + 1) / 2};
  // Per level: the visibility, its weighted bands and the plain bands summed over the
  // photos, and the uniform term's (R band_c, R) with the mean band (kSums channels).
  std::vector<cv::Mat1f> vsum(L);
  std::vector<cv::Mat3f> band_sum(L), plain(L);
  uniform_image_.resize(L);
  for (int l = 0; l < L; ++l) {
    vsum[l] = cv::Mat1f(sizes[l], 0.f);
    band_sum[l] = cv::Mat3f(sizes[l], cv::Vec3f(0, 0, 0));
    plain[l] = cv::Mat3f(sizes[l], cv::Vec3f(0, 0, 0));
    if (l == 0) continue;
    cv::Mat& U = uniform_image_[l];
    U.create(sizes[l], CV_32FC(kSums));  // continuous
    std::fill(U.ptr<float>(), U.ptr<float>() + U.total() * kSums, 0.f);
  }
  constexpr int kBatch = 16;
  for (int b0 = 0; b0 < int(n); b0 += kBatch) {
    const int b1 = std::min(int(n), b0 + kBatch);
    std::vector<std::vector<cv::Mat>> pyramids(b1 - b0);
    std::vector<std::vector<cv::Mat1f>> vis(b1 - b0), responses(b1 - b0);
    cv::parallel_for_(cv::Range(b0, b1), [&](const cv::Range& r) {
      for (int i = r.start; i < r.end; ++i) {
        const AlignedPhoto& photo = model.photos[i];
        auto& pyramid = pyramids[i - b0];
        auto& visibility = vis[i - b0];
        auto& response = responses[i - b0];
        cv::Mat3f texture;
        photo.texture.convertTo(texture, CV_32F);
        // One bank per photo: its pyramid and detail responses (texture/pyramid).
        const BlendBank one = make_blend_bank({texture}, L);
        pyramid = one.pyramids[0];
        visibility = visibility_pyramid(photo.visible, L, params.visibility_erode_px);
        response.resize(L);
        for (int l = 1; l < L; ++l)
          response[l] = detail_weight(one.responses[0][l], params.weights.alpha).mul(visibility[l]);
        if (!expression) {
          bands_[i].resize(L);
          for (int l = 1; l < L; ++l)
            fill_band(l, response[l], cv::Mat1f(), pyramid[l], bands_[i][l]);
          continue;
        }
        // T_i(x + D_i(x)): the builder's alignment of this photo, as one map (build_model).
        cv::Mat2f flow;
        photo.flow.convertTo(flow, CV_32F);
        for (int y = 0; y < flow.rows; ++y)
          for (int x = 0; x < flow.cols; ++x) flow(y, x) += cv::Vec2f(float(x), float(y));
        const cv::Mat2f tps =
            ThinPlateSpline(mean49_, photo49_[i], build_lambda).map(grid, params.tps_step);
        cv::remap(tps, to_frontal_[i], flow, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
        const cv::Mat1b visible = erode_rim(photo.frontal_visible, params.visibility_erode_px);
        cv::merge(std::vector<cv::Mat>{photo.frontal, visible}, frontal_[i]);
      }
    });
    for (int j = 0; j < b1 - b0; ++j)
      for (int l = 0; l < L; ++l) {
        cv::Mat3f v3;
        cv::merge(std::vector<cv::Mat>(3, vis[j][l]), v3);
        band_sum[l] += v3.mul(pyramids[j][l]);
        plain[l] += pyramids[j][l];
        vsum[l] += vis[j][l];
        if (l == 0) continue;
        cv::Mat& U = uniform_image_[l];
        for (int y = 0; y < sizes[l].height; ++y) {
          const float* R = responses[j][l][y];
          const cv::Vec3f* band = pyramids[j][l].ptr<cv::Vec3f>(y);
          float* u = U.ptr<float>(y);
          for (int x = 0; x < sizes[l].width; ++x, u += kSums) {
            for (int c = 0; c < 3; ++c) u[c] += R[x] * band[x][c];
            u[3] += R[x];
          }
        }
      }
  }

  // The level-0 average and the visibility-weighted mean band (used where no photo has any
  // weight).
  uniform_.resize(L);
  average_band_.resize(L);
  collapsing_.resize(L);
  upsampled_.resize(L);
  for (int l = 0; l < L; ++l) {
    const cv::Size size = sizes[l];
    cv::Mat3f avg(size);
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x)
        avg(y, x) =
            vsum[l](y, x) > 1e-3f ? band_sum[l](y, x) / vsum[l](y, x) : plain[l](y, x) / float(n);
    average_band_[l] = avg;
    // Level 0 is the mean band (l^-beta is infinite there: the uniform term alone).
    if (l == 0) continue;
    cv::Mat& U = uniform_image_[l];
    for (int y = 0; y < size.height; ++y) {
      float* u = U.ptr<float>(y);
      for (int x = 0; x < size.width; ++x, u += kSums)
        for (int c = 0; c < 3; ++c) u[4 + c] = avg(y, x)[c];
    }
    if (expression) continue;
    uniform_[l] = planar(l, U);
    U.release();
  }
  scale_.assign(L, 1.0);
}

std::vector<float> ExpressionTexture::planar(int l, const cv::Mat& sums) const {
  const int m = pixels_[l];
  std::vector<float> out(kSums * m);
  int p = 0;
  for (const Run& r : runs_[l])
    for (int x = r.x0; x < r.x1; ++x, ++p)
      for (int c = 0; c < kSums; ++c) out[c * m + p] = sums.ptr<float>(r.y)[kSums * x + c];
  return out;
}

void ExpressionTexture::fill_band(int l, const cv::Mat1f& response, const cv::Mat1f& visibility,
                                  const cv::Mat3f& band, Band& b) const {
  const int m = pixels_[l];
  b.response.resize(m);
  b.band.resize(3 * m);
  int p = 0;
  for (const Run& r : runs_[l]) {
    const float* R = response[r.y];
    const float* v = visibility.empty() ? nullptr : visibility[r.y];
    const cv::Vec3f* g = band[r.y];
    for (int x = r.x0; x < r.x1; ++x, ++p) {
      b.response[p] = v ? R[x] * v[x] : R[x];
      for (int c = 0; c < 3; ++c)
        b.band[c * m + p] =
            static_cast<std::int16_t>(std::clamp(cvRound(g[x][c] * kBandSteps), -32767, 32767));
    }
  }
}

void ExpressionTexture::warp_photo(int i, const cv::Mat2f& to_mean_coarse, std::vector<Band>& bands,
                                   cv::Mat3f& photo, cv::Mat1f& visibility) const {
  sample_frontal(frontal_[i], to_frontal_[i], to_mean_coarse, photo, visibility);
  const int L = params_.levels;
  const BlendBank one = make_blend_bank({photo}, L);
  const std::vector<cv::Mat1f> vis = gaussian_levels(visibility, L);
  bands.resize(L);
  for (int l = 1; l < L; ++l)
    fill_band(l, detail_weight(one.responses[0][l], params_.weights.alpha), vis[l],
              one.pyramids[0][l], bands[l]);
}

void ExpressionTexture::blend_level(int l, float cu, const float* U,
                                    const std::vector<Term>& terms) {
  // Level l of the collapse: the coarser levels' sum upsampled (upsampled_[l]) plus this
  // level's band. Per region pixel, (num, den) = cu (S_w, S_R) + sum_terms k_j (R_j band_j,
  // R_j); the band is num / den, the mean band where no photo has any weight. One run at a
  // time, so the sums stay in the L1 cache.
  const int m = pixels_[l];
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
    const float* a = U + 4 * m + p;  // the mean band, planar
    const cv::Vec3f* u = up[r.y] + r.x0;
    cv::Vec3f* o = out[r.y] + r.x0;
    for (int x = 0; x < w; ++x) {
      const float den = s[3 * w + x];
      if (den > 1e-30f) {
        const float inv = 1 / den;
        o[x] = u[x] + cv::Vec3f(s[x] * inv, s[w + x] * inv, s[2 * w + x] * inv);
      } else {
        o[x] = u[x] + cv::Vec3f(a[x], a[m + x], a[2 * m + x]);
      }
    }
    p += w;
    x0 = r.x1;
  }
  mean_band_to(up.rows, 0);
}

const cv::Mat3f& ExpressionTexture::synthesize(const std::vector<cv::Point2f>& target49,
                                               const std::optional<Illumination>& light) {
  if (target49.size() != mean49_.size())
    throw std::invalid_argument("texture: " + std::to_string(target49.size()) +
                                " target fiducials, expected " + std::to_string(mean49_.size()));
  const size_t n = photo49_.size();
  std::vector<double> s = expression_similarity(photo49_, target49, params_.weights.sigma);
  // A photo whose light could not be fitted is left to the uniform term.
  if (params_.light_sigma > 0 && light)
    for (size_t i = 0; i < n; ++i)
      s[i] *= photo_light_[i] ? light_similarity(*photo_light_[i], *light, params_.light_sigma) : 0;
  // Temporal smoothing of the weights (paper §7): the similarity (with the light's) is
  // their only frame-dependent factor.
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
  const bool expression = params_.mode == TextureMode::expression;
  if (expression) move_to_target(target49);
  // collapse_pyramid, each level blended straight into the sum, in buffers kept across
  // frames. Coefficients are scaled per level so the largest is 1 (similarities can be
  // 1e-30: keep floats sane).
  const cv::Mat3f* img = expression ? &warped_average_ : &average_band_[0];
  std::vector<Term> terms;
  for (int l = 1; l < L; ++l) {
    const double u = params_.weights.tau * std::pow(double(l), -params_.weights.beta);
    const float c = static_cast<float>(scale_[l]);
    terms.clear();
    for (size_t j = 0; j < K; ++j) {
      const float kj = static_cast<float>(c * k[j]);
      if (kj != 0) terms.emplace_back(expression ? &warped_bands_[j][l] : &bands_[top_[j]][l], kj);
    }
    cv::pyrUp(*img, upsampled_[l], average_band_[l].size());
    blend_level(l, static_cast<float>(c * u),
                expression ? warped_uniform_[l].data() : uniform_[l].data(), terms);
    img = &collapsing_[l];
  }
  // The collapse of blended bands overshoots at sharp dark edges (nostrils, lashes: to -41 on
  // a real driver, in every frame); no colour is below black or above white.
  if (L > 1) {
    cv::Mat3f& sum = collapsing_[L - 1];
    cv::max(sum, cv::Scalar::all(0), sum);
    cv::min(sum, cv::Scalar::all(255), sum);
  }
  if (!expression) return *img;
  cv::Mat3f& texture = L > 1 ? collapsing_[L - 1] : warped_average_;
  fill_mouth(target49, k, texture);
  return texture;
}

void ExpressionTexture::fill_mouth(const std::vector<cv::Point2f>& target49,
                                   const std::vector<double>& k, cv::Mat3f& texture) const {
  // The inner-lip polygon of the target (iBUG 61-63, 65-67; 60 and 64 are not fiducials),
  // feathered: there the texture is the expression term alone, the K photos most like the
  // target, whose mouths are open as far: the uniform term's mean mouth is closed lips.
  if (k.empty() || !(k[0] > 0)) return;  // no photo has an expression weight
  static constexpr int kInnerLip[] = {43, 44, 45, 46, 47, 48};
  constexpr int kShift = 3;
  std::vector<cv::Point> poly;
  for (int i : kInnerLip)
    poly.emplace_back(cvRound(target49[i].x * (1 << kShift)),
                      cvRound(target49[i].y * (1 << kShift)));
  // Only the polygon's box and the feather's reach around it.
  const int reach = cvCeil(3 * params_.mouth_feather_px) + 1;
  cv::Rect box = cv::boundingRect(poly);
  box = cv::Rect(box.x >> kShift, box.y >> kShift, (box.width >> kShift) + 2,
                 (box.height >> kShift) + 2);
  box = (box - cv::Point(reach, reach) + cv::Size(2 * reach, 2 * reach)) &
        cv::Rect(0, 0, texture.cols, texture.rows);
  if (box.empty()) return;
  for (cv::Point& q : poly) q -= cv::Point(box.x << kShift, box.y << kShift);
  cv::Mat1f mask(box.size(), 0.f);
  cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{poly}, 1.0, cv::LINE_AA, kShift);
  cv::GaussianBlur(mask, mask, {0, 0}, params_.mouth_feather_px, 0, cv::BORDER_CONSTANT);
  const double top = k[0];
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) {
      const float m = mask(y, x);
      if (m < 1e-3f) continue;
      const int gy = box.y + y, gx = box.x + x;
      cv::Vec3f num(0, 0, 0);
      float den = 0;
      for (size_t j = 0; j < warped_photo_.size(); ++j) {
        const float w = static_cast<float>(k[j] / top) * warped_visible_[j](gy, gx);
        num += w * warped_photo_[j](gy, gx);
        den += w;
      }
      if (den > 1e-6f) texture(gy, gx) = (1 - m) * texture(gy, gx) + m * num / den;
    }
}

void ExpressionTexture::move_to_target(const std::vector<cv::Point2f>& target49) {
  // psi: the smooth TPS taking the target fiducials to the mean ones, so that photo i seen
  // at target pixel y is its frontalized image at T_i(psi(y) + D_i(psi(y))).
  const int L = params_.levels;
  const cv::Size grid = average_band_[L - 1].size();
  const cv::Mat2f psi =
      ThinPlateSpline(target49, mean49_, params_.tps_lambda).map(grid, params_.tps_step);
  if (!uv_nodes_) {
    uv_system_.emplace(mean49_, params_.tps_lambda);
    uv_nodes_.emplace(*uv_system_, grid, params_.tps_step);
  }
  uv_ = ThinPlateSpline(*uv_system_, target49).map(*uv_nodes_);
  // psi where cv::resize reads a half-size map to upsample it: full-grid (2i + 0.5, 2j + 0.5).
  const cv::Size half((grid.width + 1) / 2, (grid.height + 1) / 2);
  cv::Mat2f psi_half(half);
  for (int y = 0; y < half.height; ++y)
    for (int x = 0; x < half.width; ++x)
      psi_half(y, x) = bilinear(psi, {(x + 0.5f) * grid.width / half.width - 0.5f,
                                      (y + 0.5f) * grid.height / half.height - 0.5f});
  const int K = static_cast<int>(top_.size());
  warped_bands_.resize(K);
  warped_photo_.resize(K);
  warped_visible_.resize(K);
  cv::parallel_for_(cv::Range(0, K), [&](const cv::Range& r) {
    for (int j = r.start; j < r.end; ++j)
      warp_photo(top_[j], psi_half, warped_bands_[j], warped_photo_[j], warped_visible_[j]);
  });
  // The uniform sums, low-pass, move by psi at each level's scale: a level-l pixel (x, y)
  // is the finest level's (s x, s y), s = 2^(levels - 1 - l). Only the region's pixels are
  // moved, straight into the planar layout the blend reads; beyond the region, which
  // nothing samples, the mean band stays where it is, but at level 0 it is the uniform
  // term itself and moves too.
  const auto at_level = [&](int s, int y, int x) {
    return psi(std::min(s * y, grid.height - 1), std::min(s * x, grid.width - 1)) / s;
  };
  const cv::Size coarsest = average_band_[0].size();
  cv::Mat2f map(coarsest);
  for (int y = 0; y < coarsest.height; ++y)
    for (int x = 0; x < coarsest.width; ++x) map(y, x) = at_level(1 << (L - 1), y, x);
  renew(warped_average_, coarsest);
  cv::remap(average_band_[0], warped_average_, map, cv::noArray(), cv::INTER_LINEAR,
            cv::BORDER_REPLICATE);
  struct Sums {
    float v[kSums];
  };
  warped_uniform_.resize(L);
  for (int l = 1; l < L; ++l) {
    const cv::Mat& U = uniform_image_[l];
    const auto* sums = reinterpret_cast<const Sums*>(U.ptr<float>(0));
    const int stride = static_cast<int>(U.step / sizeof(Sums)), m = pixels_[l];
    const int s = 1 << (L - 1 - l);
    std::vector<float>& out = warped_uniform_[l];
    out.resize(kSums * m);
    int p = 0;
    for (const Run& r : runs_[l])
      for (int x = r.x0; x < r.x1; ++x, ++p) {
        const cv::Vec2f q = at_level(s, r.y, x);
        const Sums v = bilinear_packed(sums, bilinear_tap(U.size(), stride, {q[0], q[1]}));
        for (int c = 0; c < kSums; ++c) out[c * m + p] = v.v[c];
      }
  }
}

cv::Mat1f ExpressionTexture::weight(int photo, int level) const {
  assert(photo >= 0 && photo < photos() && level >= 0 && level < params_.levels);
  assert(params_.mode == TextureMode::neutral);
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
