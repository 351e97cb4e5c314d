#include "render/colour_match.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <utility>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "face/skin_colour.hpp"

namespace persona {
namespace {

// The colour match works on the face at half this width or more (px): the skin test per
// pixel needs no more, and CIELAB conversions cost some 20 ns a pixel. (OpenCV's 8-bit
// conversion is quicker, but its rounding moved the means: clip03's self-reenactment
// lost 0.4 dB.)
constexpr int kWorkWidth = 96;
// Its local means are taken on a coarser grid, where the Gaussian spans this many cells: the
// field is smooth at that scale, and a blur of 100 taps at the working scale costs milliseconds.
constexpr double kCoarseSigma = 3;
// The field is kept between frames on this grid over the face's box and its ring.
constexpr int kFieldSize = 48;

// "local" moves the luma by a gain, linearly up to a knee this share of the way from the
// target to white, and rolls off above it what would pass white: the puppet's highlights
// under a paler driver's skin stay highlights instead of clipping to white patches.
constexpr float kLinearShare = 0.5f;

// Gamma-encoded luma and colour differences (BT.601, zero-centred): the chroma of a colour
// and of its scaled copy are in proportion to their luma.
struct Luma {
  float y, cr, cb;
};
Luma luma_of(const cv::Vec3f& bgr) {
  const float y = 0.114f * bgr[0] + 0.587f * bgr[1] + 0.299f * bgr[2];
  return {y, 0.713f * (bgr[2] - y), 0.564f * (bgr[0] - y)};
}

// One pixel under the field's (luma gain, chroma shift per unit luma (cr, cb), knee): the
// luma scaled and, where the gain would take it past white, the range from the knee to
// there rolled into the range from the knee to white (slope 1 at the knee); its chroma per
// unit luma shifted. Black stays black, the local mean goes to the target exactly, and a
// gain of 1 or less changes nothing but the colour.
cv::Vec3f transferred(const cv::Vec3f& bgr, const cv::Vec4f& t) {
  const Luma l = luma_of(bgr);
  float y = t[0] * l.y;
  const float knee = t[3], headroom = 255 - knee, over = 255 * t[0] - knee;
  if (y > knee && over > headroom) {
    const float d = y - knee;
    y = knee + d / (1 + d * (1 / headroom - 1 / over));
  }
  const float per = 1 / std::max(l.y, 1.f);
  const float cr = y * (l.cr * per + t[1]), cb = y * (l.cb * per + t[2]);
  return {y + 1.773f * cb, y - 0.714f * cr - 0.344f * cb, y + 1.403f * cr};
}

// Normalised convolution on a grid of `cells` x `cells` working pixels (which divide the
// images): the weighted local mean of `values` (weights `w`) under a Gaussian of `sigma`
// working pixels, and the blurred weight, which says how much of the neighbourhood was
// measured.
void local_mean(const cv::Mat3f& values, const cv::Mat1f& w, int cells, double sigma,
                cv::Mat3f& mean, cv::Mat1f& weight) {
  assert(values.cols % cells == 0 && values.rows % cells == 0);
  // The cells' weighted sums and mean weights, in one pass.
  const cv::Size coarse(values.cols / cells, values.rows / cells);
  mean.create(coarse);
  weight.create(coarse);
  mean.setTo(cv::Scalar::all(0));
  weight.setTo(0);
  const float share = 1.f / static_cast<float>(cells * cells);
  for (int y = 0; y < values.rows; ++y) {
    cv::Vec3f* m = mean[y / cells];
    float* n = weight[y / cells];
    for (int x = 0; x < values.cols; ++x) {
      m[x / cells] += values(y, x) * w(y, x);
      n[x / cells] += share * w(y, x);
    }
  }
  cv::GaussianBlur(mean, mean, {0, 0}, sigma / cells);
  cv::GaussianBlur(weight, weight, {0, 0}, sigma / cells);
  for (int y = 0; y < coarse.height; ++y)
    for (int x = 0; x < coarse.width; ++x) mean(y, x) /= std::max(weight(y, x), 1e-6f) / share;
}

// `src` averaged over cells of k x k pixels (k a power of two that divides its size), into
// `dst` (which may be a view): halved k's log2 times, each on OpenCV's vectorised 2x path.
void cells_mean(const cv::Mat& src, int k, cv::OutputArray dst) {
  assert(src.cols % k == 0 && src.rows % k == 0 && (k & (k - 1)) == 0);
  cv::Mat level = src;
  for (; k > 1; k /= 2) {
    cv::Mat half;
    cv::resize(level, half, level.size() / 2, 0, 0, cv::INTER_AREA);
    level = half;
  }
  level.copyTo(dst);
}

// A view of `size` on `buffer`, which grows (by a quarter more than asked) but never shrinks:
// the face's box changes by a pixel from frame to frame, and a new buffer each time would
// cost its pages' first touch.
template <class T>
cv::Mat_<T> view_of(cv::Mat_<T>& buffer, cv::Size size) {
  if (buffer.cols < size.width || buffer.rows < size.height)
    buffer.create(std::max(buffer.rows, size.height + size.height / 4),
                  std::max(buffer.cols, size.width + size.width / 4));
  return buffer(cv::Rect({0, 0}, size));
}

}  // namespace

ColourMode ColourMatchParams::mode_of(const std::string& name) {
  if (name == "gain") return ColourMode::gain;
  if (name == "rct") return ColourMode::rct;
  if (name == "local") return ColourMode::local;
  throw std::invalid_argument("render.colour_match: not a mode (gain, rct, local): " + name);
}

void ColourMatch::smooth(cv::Mat& state, const cv::Mat& now) {
  if (!ready_ || state.size() != now.size() || state.type() != now.type())
    state = now.clone();
  else
    cv::addWeighted(state, params_.smoothing, now, 1 - params_.smoothing, 0, state);
}

void ColourMatch::apply(const cv::Mat3b& frame, const cv::Rect& box, const cv::Mat1f& coverage,
                        cv::Mat3f& colour) {
  CV_Assert(coverage.size() == box.size() && colour.size() == box.size() &&
            (box & cv::Rect(0, 0, frame.cols, frame.rows)) == box);
  // The working images are made from the face before its match ("gain" needs them only
  // for the skin map).
  if (params_.mode != ColourMode::gain || params_.skin_map) prepare(frame, box, coverage, colour);
  switch (params_.mode) {
    case ColourMode::gain:
      apply_gain(frame(box), coverage, colour);
      break;
    case ColourMode::rct:
      apply_rct(colour);
      break;
    case ColourMode::local:
      apply_local(colour);
      break;
  }
  if (params_.skin_map) driver_skin_over();
}

void ColourMatch::apply_gain(const cv::Mat3b& driver, const cv::Mat1f& coverage,
                             cv::Mat3f& colour) {
  // The puppet's mean colour over the fully covered pixels to the driver's there.
  cv::Vec3d sum_puppet(0, 0, 0);
  std::int64_t sum_driver[3] = {0, 0, 0};  // exact
  for (int y = 0; y < coverage.rows; ++y)
    for (int x = 0; x < coverage.cols; ++x)
      if (coverage(y, x) >= 1) {
        sum_puppet += cv::Vec3d(colour(y, x));
        for (int k = 0; k < 3; ++k) sum_driver[k] += driver(y, x)[k];
      }
  cv::Mat1f now(1, 3);
  for (int k = 0; k < 3; ++k)
    now(k) = sum_puppet[k] <= 0
                 ? (ready_ ? gain_.at<float>(k) : 1.f)
                 : static_cast<float>(std::clamp(double(sum_driver[k]) / sum_puppet[k], 0.5, 2.0));
  smooth(gain_, now);
  ready_ = true;
  const cv::Vec3f g(gain_.at<float>(0), gain_.at<float>(1), gain_.at<float>(2));
  colour.forEach([&](cv::Vec3f& c, const int*) { c = c.mul(g); });
}

void ColourMatch::apply_rct(cv::Mat3f& colour) {
  // The statistics of both skins at the working scale, where the face fully covers.
  const Working& w = work_;
  const cv::Mat1b covered = w.cover >= 0.999f;
  cv::Mat1b wd = (w.wd > 0) & covered, wp = w.wp > 0;
  cv::Scalar md, sd, mp, sp;
  cv::meanStdDev(w.driver, md, sd, wd);
  cv::meanStdDev(w.puppet, mp, sp, wp);
  const bool both = cv::countNonZero(wd) > 0 && cv::countNonZero(wp) > 0;
  cv::Mat1f now(2, 3);
  for (int k = 0; k < 3; ++k) {
    const bool measured = both && sp[k] > 1e-3;
    now(0, k) = measured ? static_cast<float>(std::clamp(sd[k] / sp[k], 0.5, 2.0)) : 1.f;
    now(1, k) = measured ? static_cast<float>(md[k] - now(0, k) * mp[k]) : 0.f;
  }
  smooth(gain_, now);
  ready_ = true;
  const cv::Mat1f g = gain_;
  to_lab(colour, lab_);
  lab_.forEach([&](cv::Vec3f& c, const int*) {
    for (int k = 0; k < 3; ++k) c[k] = g(0, k) * c[k] + g(1, k);
  });
  bgr_of_lab(lab_, colour);
}

void ColourMatch::prepare(const cv::Mat3b& frame, const cv::Rect& box, const cv::Mat1f& coverage,
                          const cv::Mat3f& colour) {
  Working& w = work_;
  // The box grown by the ring, where the driver's skin counts; it is read in cells of k x k
  // pixels, k the least power of two that brings the box within the working width.
  int k = 1;
  while (box.width > k * kWorkWidth) k *= 2;
  w.sigma = std::max(0.5, params_.sigma * box.width / k);
  w.cells = std::max(1, static_cast<int>(w.sigma / kCoarseSigma));
  const int grow = cvRound(params_.ring * box.width);
  w.ring = cv::Rect(box.x - grow, box.y - grow, box.width + 2 * grow, box.height + 2 * grow) &
           cv::Rect(0, 0, frame.cols, frame.rows);
  // Read in whole cells of the local means' grid too: the ring padded by its edge pixels.
  const int whole = k * w.cells;
  w.padded = cv::Size((w.ring.width + whole - 1) / whole * whole,
                      (w.ring.height + whole - 1) / whole * whole);
  w.inner = box - w.ring.tl();
  const cv::Size work(w.padded.width / k, w.padded.height / k);
  // The box's whole cells.
  const auto cells_of = [k](int from, int length) {
    const int first = (from + k - 1) / k;
    return std::pair(first, std::max(0, (from + length) / k - first));
  };
  const auto [cx, cw] = cells_of(w.inner.x, w.inner.width);
  const auto [cy, ch] = cells_of(w.inner.y, w.inner.height);
  w.inner_work = cv::Rect(cx, cy, cw, ch) & cv::Rect({0, 0}, work);
  // The driver over the ring, the puppet's colour and coverage over the box, at that scale.
  cv::copyMakeBorder(frame(w.ring), w.driver_full, 0, w.padded.height - w.ring.height, 0,
                     w.padded.width - w.ring.width, cv::BORDER_REPLICATE);
  cells_mean(w.driver_full, k, w.driver_bgr);
  to_lab(w.driver_bgr, w.driver);
  w.cover.create(work);
  w.cover.setTo(0);
  w.puppet.create(work);
  w.puppet.setTo(cv::Scalar::all(0));
  if (!w.inner_work.empty()) {
    const cv::Rect cells(w.inner_work.x * k - w.inner.x, w.inner_work.y * k - w.inner.y,
                         w.inner_work.width * k, w.inner_work.height * k);
    cv::Mat1f cover = w.cover(w.inner_work);
    colour(cells).convertTo(w.puppet_full, CV_8U);
    cells_mean(w.puppet_full, k, w.puppet_bgr);
    cells_mean(coverage(cells), k, cover);
    // The colour is zero where nothing covers: unmultiply where the face covers the pixel.
    for (int y = 0; y < cover.rows; ++y)
      for (int x = 0; x < cover.cols; ++x)
        if (cover(y, x) > 1e-3f) {
          cv::Vec3b& c = w.puppet_bgr(y, x);
          for (int i = 0; i < 3; ++i) c[i] = cv::saturate_cast<uchar>(c[i] / cover(y, x));
        }
    cv::Mat3f lab = w.puppet(w.inner_work);
    to_lab(w.puppet_bgr, lab);
  }
  const cv::Mat1b covered = w.cover >= 0.999f;
  // Every other pixel each way: the medians of thousands of pixels are as good.
  w.driver_skin = SkinColour::of(w.driver, covered, 2);
  w.puppet_skin = SkinColour::of(w.puppet, covered, 2);
  // Weights: the driver's skin anywhere in the ring, the puppet's skin where it fully covers.
  w.wd.create(work);
  w.wp.create(work);
  for (int y = 0; y < work.height; ++y)
    for (int x = 0; x < work.width; ++x) {
      w.wd(y, x) = w.driver_skin.contains(w.driver(y, x)) ? 1.f : 0.f;
      w.wp(y, x) = covered(y, x) && w.puppet_skin.contains(w.puppet(y, x)) ? 1.f : 0.f;
    }
}

void ColourMatch::apply_local(cv::Mat3f& colour) {
  const Working& w = work_;
  cv::Mat3f md, mp;
  cv::Mat1f nd, np;
  local_mean(w.driver, w.wd, w.cells, w.sigma, md, nd);
  local_mean(w.puppet, w.wp, w.cells, w.sigma, mp, np);
  // The offset where both were measured; elsewhere that of the skins' medians, so a face
  // whose surroundings show no skin still matches as a whole.
  const cv::Vec3f global = w.driver_skin.centre - w.puppet_skin.centre;
  const bool any = w.driver_skin.spread[0] > 0 && w.puppet_skin.spread[0] > 0;
  cv::Mat3f target(md.size());
  for (int y = 0; y < md.rows; ++y)
    for (int x = 0; x < md.cols; ++x) {
      const float trust = std::min(1.f, std::min(nd(y, x), np(y, x)) / 0.25f);
      const cv::Vec3f offset =
          any ? trust * (md(y, x) - mp(y, x)) + (1 - trust) * global : cv::Vec3f(0, 0, 0);
      target(y, x) = mp(y, x) + offset;
    }
  // As a field of (luma gain, two chroma shifts, knee): the local mean's colour moved, the
  // detail kept (src/render/colour_match.hpp).
  cv::Mat3f from, to;
  bgr_of_lab(mp, from);
  bgr_of_lab(target, to);
  cv::Mat4f transfer(md.size());
  for (int y = 0; y < md.rows; ++y)
    for (int x = 0; x < md.cols; ++x) {
      const Luma f = luma_of(from(y, x)), t = luma_of(to(y, x));
      const float yf = std::max(f.y, 1.f), yt = std::max(t.y, 1.f);
      transfer(y, x) = {std::clamp(yt / yf, 0.25f, 4.f), t.cr / yt - f.cr / yf,
                        t.cb / yt - f.cb / yf, std::min(250.f, yt + kLinearShare * (255 - yt))};
    }
  cv::Mat4f field;
  cv::resize(transfer, field, {kFieldSize, kFieldSize}, 0, 0, cv::INTER_LINEAR);
  smooth(field_, field);
  ready_ = true;
  cv::Mat4f full = view_of(upsampled_, w.padded);
  cv::resize(field_, full, full.size(), 0, 0, cv::INTER_LINEAR);
  for (int y = 0; y < colour.rows; ++y) {
    cv::Vec3f* c = colour[y];
    const cv::Vec4f* t = full[w.inner.y + y] + w.inner.x;
    for (int x = 0; x < colour.cols; ++x) c[x] = transferred(c[x], t[x]);
  }
}

void ColourMatch::driver_skin_over() {
  const Working& w = work_;
  // Smoothed over a working pixel (k frame pixels), then its tails cut: the edge stays where
  // the skin test put it, and hair a few working pixels away from it is the frame's own.
  cv::Mat1f soft;
  cv::GaussianBlur(w.wd, soft, {0, 0}, 1.0);
  soft = (soft - 0.25) * 2;
  soft = cv::min(cv::max(soft, 0.f), 1.f);
  cv::Mat1f full = view_of(skin_full_, w.padded);
  cv::resize(soft, full, full.size(), 0, 0, cv::INTER_LINEAR);
  skin_ = full(w.inner);
}

}  // namespace persona
