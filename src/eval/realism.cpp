#include "eval/realism.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "face/skin_colour.hpp"

namespace persona::eval {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

cv::Mat ellipse(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * radius + 1, 2 * radius + 1});
}

cv::Mat1b eroded(const cv::Mat1b& m, int r) {
  cv::Mat1b out;
  cv::erode(m, out, ellipse(r), {-1, -1}, 1, cv::BORDER_CONSTANT, 0);
  return out;
}

cv::Mat1b dilated(const cv::Mat1b& m, int r) {
  cv::Mat1b out;
  cv::dilate(m, out, ellipse(r));
  return out;
}

double median_of(std::vector<double> v) {
  if (v.empty()) return kNaN;
  const auto mid = v.begin() + static_cast<long>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// The part of a frame within `margin` px of a region (and of a face): what the figures read.
cv::Rect around(const cv::Mat1b& region, const cv::Mat1b& face, int margin) {
  cv::Rect r = cv::boundingRect(region);
  if (!face.empty()) r |= cv::boundingRect(face);
  r = cv::Rect(r.x - margin, r.y - margin, r.width + 2 * margin, r.height + 2 * margin);
  return r & cv::Rect(0, 0, region.cols, region.rows);
}

double deg(double rad) {
  return rad * 180 / CV_PI;
}
double rad(double deg) {
  return deg * CV_PI / 180;
}

}  // namespace

RealismParams RealismParams::from_config(const Config& cfg) {
  RealismParams p;
  p.changed_level = cfg.real("eval.changed_level", 1, 255);
  p.changed_low = cfg.real("eval.changed_low", 1, 255);
  p.changed_grow_px = static_cast<int>(cfg.integer("eval.changed_grow_px", 0, 128));
  p.band_px = static_cast<int>(cfg.integer("eval.seam_band_px", 1, 32));
  p.ring_px = static_cast<int>(cfg.integer("eval.colour_ring_px", 1, 64));
  p.highlight_sigma = cfg.real("eval.highlight_sigma", 0.5, 32);
  p.highlight_quantile = cfg.real("eval.highlight_quantile", 0.5, 1);
  p.highlight_margin_px = static_cast<int>(cfg.integer("eval.highlight_margin_px", 0, 64));
  return p;
}

cv::Mat1b replaced_region(const cv::Mat3b& driver, const cv::Mat3b& output, const cv::Mat1b& face,
                          const RealismParams& params) {
  CV_Assert(driver.size() == output.size() && face.size() == driver.size());
  const cv::Rect box = cv::boundingRect(face);
  if (box.empty()) return {};
  // Where to look: the face's box grown by its own size each way (a forehead, a neck, a
  // feather), not the frame's corners, where a visible label may differ too.
  const cv::Rect roi =
      cv::Rect(box.x - box.width, box.y - box.height, 3 * box.width, 3 * box.height) &
      cv::Rect(0, 0, driver.cols, driver.rows);
  cv::Mat3f d, o;
  driver(roi).convertTo(d, CV_32F);
  output(roi).convertTo(o, CV_32F);
  cv::GaussianBlur(d, d, {0, 0}, 1.0);
  cv::GaussianBlur(o, o, {0, 0}, 1.0);
  cv::Mat1b changed(roi.size()), fading(roi.size()), grown;
  for (int y = 0; y < roi.height; ++y)
    for (int x = 0; x < roi.width; ++x) {
      const cv::Vec3f a = d(y, x), b = o(y, x);
      const float diff =
          std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
      changed(y, x) = diff >= params.changed_level ? 255 : 0;
      fading(y, x) = diff >= params.changed_low ? 255 : 0;
    }
  // A blend that fades the change out over tens of pixels ends where the change does: grown
  // (one pixel a step, changed_grow_px steps) into what still differs by changed_low.
  for (int i = 0; i < params.changed_grow_px; ++i) {
    cv::dilate(changed, grown, ellipse(1));
    grown &= fading;
    if (cv::countNonZero(grown != changed) == 0) break;
    std::swap(changed, grown);
  }
  cv::morphologyEx(changed, changed, cv::MORPH_CLOSE, ellipse(2));
  cv::Mat1i labels;
  const int n = cv::connectedComponents(changed, labels, 8, CV_32S);
  std::vector<long> over_face(n, 0);
  const cv::Mat1b face_roi = face(roi);
  for (int y = 0; y < roi.height; ++y)
    for (int x = 0; x < roi.width; ++x)
      if (face_roi(y, x) && labels(y, x) > 0) over_face[labels(y, x)]++;
  const long best = std::max_element(over_face.begin(), over_face.end()) - over_face.begin();
  if (best == 0 || over_face[best] < cv::countNonZero(face_roi) / 4) return {};
  // The component, its holes (eyes or lips the output left as they were) filled: flood the
  // outside from a one-pixel frame around it.
  cv::Mat1b padded(roi.height + 2, roi.width + 2, uchar(0));
  cv::Mat1b inner = padded(cv::Rect(1, 1, roi.width, roi.height));
  inner.setTo(255, labels == best);
  cv::Mat1b outside = padded.clone();
  cv::floodFill(outside, {0, 0}, 128);
  cv::Mat1b region(driver.size(), uchar(0));
  region(roi).setTo(255, outside(cv::Rect(1, 1, roi.width, roi.height)) != 128);
  if (cv::countNonZero(region) > 0.8 * roi.area()) return {};
  return region;
}

SeamEnergy seam_energy(const cv::Mat3b& driver_frame, const cv::Mat3b& output_frame,
                       const cv::Mat1b& region_frame, const RealismParams& params) {
  CV_Assert(driver_frame.size() == output_frame.size() &&
            region_frame.size() == driver_frame.size());
  if (region_frame.empty() || cv::countNonZero(region_frame) == 0) return {};
  const cv::Rect roi = around(region_frame, {}, 4 * params.band_px + 2);
  const cv::Mat3b driver = driver_frame(roi), output = output_frame(roi);
  const cv::Mat1b region = region_frame(roi);
  // The border's normal: the gradient of the region smoothed over the band's width.
  cv::Mat1f soft, nx, ny;
  region.convertTo(soft, CV_32F, 1 / 255.0);
  cv::GaussianBlur(soft, soft, {0, 0}, params.band_px);
  cv::Sobel(soft, nx, CV_32F, 1, 0);
  cv::Sobel(soft, ny, CV_32F, 0, 1);
  const cv::Mat1b band = dilated(region, params.band_px) & ~eroded(region, params.band_px);
  std::array<double, 2> energy = {0, 0};
  long count = 0;
  std::array<cv::Mat1f, 2> gx, gy;
  const std::array<const cv::Mat3b*, 2> images = {&output, &driver};
  for (int k = 0; k < 2; ++k) {
    cv::Mat1b gray;
    cv::cvtColor(*images[k], gray, cv::COLOR_BGR2GRAY);
    cv::Sobel(gray, gx[k], CV_32F, 1, 0, 3, 1 / 8.0);  // gray levels per pixel
    cv::Sobel(gray, gy[k], CV_32F, 0, 1, 3, 1 / 8.0);
  }
  for (int y = 1; y + 1 < band.rows; ++y)
    for (int x = 1; x + 1 < band.cols; ++x) {
      if (!band(y, x)) continue;
      const float mx = nx(y, x), my = ny(y, x), m = std::hypot(mx, my);
      if (m < 1e-4f) continue;
      for (int k = 0; k < 2; ++k) {
        const double g = (gx[k](y, x) * mx + gy[k](y, x) * my) / m;
        energy[k] += g * g;
      }
      ++count;
    }
  if (count == 0) return {};
  return {energy[0] / count, energy[1] / count};
}

double ciede2000(const cv::Vec3d& lab1, const cv::Vec3d& lab2) {
  const double c1 = std::hypot(lab1[1], lab1[2]), c2 = std::hypot(lab2[1], lab2[2]);
  const double c_bar7 = std::pow((c1 + c2) / 2, 7), p25 = std::pow(25.0, 7);
  const double g = 0.5 * (1 - std::sqrt(c_bar7 / (c_bar7 + p25)));
  const double a1 = (1 + g) * lab1[1], a2 = (1 + g) * lab2[1];
  const double cp1 = std::hypot(a1, lab1[2]), cp2 = std::hypot(a2, lab2[2]);
  const auto hue = [](double a, double b) {
    if (a == 0 && b == 0) return 0.0;
    const double h = deg(std::atan2(b, a));
    return h < 0 ? h + 360 : h;
  };
  const double h1 = hue(a1, lab1[2]), h2 = hue(a2, lab2[2]);
  const double dl = lab2[0] - lab1[0], dc = cp2 - cp1;
  double dh = 0;
  if (cp1 * cp2 != 0) {
    dh = h2 - h1;
    if (dh > 180) dh -= 360;
    if (dh < -180) dh += 360;
  }
  const double dH = 2 * std::sqrt(cp1 * cp2) * std::sin(rad(dh / 2));
  const double l_bar = (lab1[0] + lab2[0]) / 2, c_bar = (cp1 + cp2) / 2;
  double h_bar = h1 + h2;
  if (cp1 * cp2 != 0) {
    if (std::abs(h1 - h2) <= 180)
      h_bar = (h1 + h2) / 2;
    else
      h_bar = h1 + h2 < 360 ? (h1 + h2 + 360) / 2 : (h1 + h2 - 360) / 2;
  }
  const double t = 1 - 0.17 * std::cos(rad(h_bar - 30)) + 0.24 * std::cos(rad(2 * h_bar)) +
                   0.32 * std::cos(rad(3 * h_bar + 6)) - 0.20 * std::cos(rad(4 * h_bar - 63));
  const double theta = 30 * std::exp(-std::pow((h_bar - 275) / 25, 2));
  const double c_bar7p = std::pow(c_bar, 7);
  const double rc = 2 * std::sqrt(c_bar7p / (c_bar7p + p25));
  const double l50 = (l_bar - 50) * (l_bar - 50);
  const double sl = 1 + 0.015 * l50 / std::sqrt(20 + l50);
  const double sc = 1 + 0.045 * c_bar, sh = 1 + 0.015 * c_bar * t;
  const double rt = -std::sin(rad(2 * theta)) * rc;
  const double l = dl / sl, c = dc / sc, h = dH / sh;
  return std::sqrt(l * l + c * c + h * h + rt * c * h);
}

double border_colour_difference(const cv::Mat3b& driver_frame, const cv::Mat3b& output_frame,
                                const cv::Mat1b& region_frame, const cv::Mat1b& face_frame,
                                const RealismParams& params) {
  CV_Assert(driver_frame.size() == output_frame.size() &&
            region_frame.size() == driver_frame.size() && face_frame.size() == driver_frame.size());
  if (region_frame.empty() || cv::countNonZero(region_frame) == 0) return kNaN;
  const cv::Rect roi = around(region_frame, face_frame, params.band_px + params.ring_px + 2);
  const cv::Mat3b driver = driver_frame(roi), output = output_frame(roi);
  const cv::Mat1b region = region_frame(roi), face = face_frame(roi);
  const cv::Mat3f ld = to_lab(driver), lo = to_lab(output);
  // Where the driver shows skin (its face's colour, src/face/skin_colour.hpp).
  const SkinColour skin = SkinColour::of(ld, face);
  const int gap = params.band_px, w = params.ring_px;
  const cv::Mat1b inner = eroded(region, gap) & ~eroded(region, gap + w);
  const cv::Mat1b outer = dilated(region, gap + w) & ~dilated(region, gap);
  const cv::Moments m = cv::moments(region, true);
  const double cx = m.m10 / m.m00, cy = m.m01 / m.m00;
  constexpr int kSectors = 24;
  struct Sums {
    cv::Vec3d in_d{0, 0, 0}, in_o{0, 0, 0}, out_d{0, 0, 0}, out_o{0, 0, 0};
    int n_in = 0, n_out = 0;
  };
  std::array<Sums, kSectors> sectors{};
  for (int y = 0; y < region.rows; ++y)
    for (int x = 0; x < region.cols; ++x) {
      const bool in = inner(y, x), out = outer(y, x);
      if (!(in || out) || !skin.contains(ld(y, x))) continue;
      const double a = std::atan2(y - cy, x - cx) + CV_PI;
      Sums& s = sectors[std::min(kSectors - 1, static_cast<int>(a / (2 * CV_PI) * kSectors))];
      if (in)
        s.in_d += cv::Vec3d(ld(y, x)), s.in_o += cv::Vec3d(lo(y, x)), s.n_in++;
      else
        s.out_d += cv::Vec3d(ld(y, x)), s.out_o += cv::Vec3d(lo(y, x)), s.n_out++;
    }
  std::vector<double> steps;
  for (const Sums& s : sectors) {
    if (s.n_in < 10 || s.n_out < 10) continue;
    const double out = ciede2000(s.in_o / s.n_in, s.out_o / s.n_out);
    const double own = ciede2000(s.in_d / s.n_in, s.out_d / s.n_out);
    steps.push_back(out - own);
  }
  return steps.size() < 4 ? kNaN : median_of(steps);
}

HighlightReference::HighlightReference(const std::vector<cv::Mat3b>& photos,
                                       const std::vector<cv::Mat1b>& visible, const cv::Mat1b& mask,
                                       const RealismParams& params)
    : sigma_(params.highlight_sigma), face_(mask.clone()) {
  CV_Assert(photos.size() == visible.size());
  measured_ = cv::Mat1b(mask.size(), uchar(0));
  // The face's rim is the seam's, where the output meets the driver's neck and hair.
  const cv::Mat1b inner = eroded(mask, params.highlight_margin_px);
  threshold_ = cv::Mat1f(mask.size(), std::numeric_limits<float>::infinity());
  if (photos.empty()) return;
  std::vector<Standout> s;
  for (size_t i = 0; i < photos.size(); ++i) s.push_back(standout(photos[i], visible[i]));
  std::vector<float> at;
  constexpr size_t kMinPhotos = 5;  // fewer saw the pixel: no threshold there
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x) {
      if (!inner(y, x)) continue;
      at.clear();
      for (size_t i = 0; i < photos.size(); ++i)
        if (s[i].skin(y, x)) at.push_back(s[i].excess(y, x));
      if (at.size() < kMinPhotos) continue;
      const auto q = at.begin() + std::min<long>(static_cast<long>(at.size()) - 1,
                                                 std::lround(params.highlight_quantile *
                                                             static_cast<double>(at.size() - 1)));
      std::nth_element(at.begin(), q, at.end());
      threshold_(y, x) = *q;
      measured_(y, x) = 255;
    }
  cv::dilate(threshold_, threshold_, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < photos.size(); ++i)
    if (const double v = share(photos[i], visible[i]); !std::isnan(v)) sum += v, ++n;
  if (n > 0) photos_share_ = sum / n;
}

HighlightReference::Standout HighlightReference::standout(const cv::Mat3b& texture,
                                                          const cv::Mat1b& visible) const {
  // Skin only: the face's own colour (src/face/skin_colour.hpp) where it was seen, so a
  // hairline, brows or a driver's hair over the forehead are neither blotches nor the
  // neighbourhood a blotch is measured against (a normalised blur).
  CV_Assert(texture.size() == face_.size() && visible.size() == face_.size());
  const cv::Mat3f lab = to_lab(texture);
  const cv::Mat1b seen = face_ & visible;
  const SkinColour colour = SkinColour::of(lab, seen, 2);
  Standout s;
  s.skin = cv::Mat1b(seen.size(), uchar(0));
  for (int y = 0; y < seen.rows; ++y)
    for (int x = 0; x < seen.cols; ++x)
      if (seen(y, x) && colour.contains(lab(y, x))) s.skin(y, x) = 255;
  cv::Mat1f light, weight, local, norm;
  cv::extractChannel(lab, light, 0);
  s.skin.convertTo(weight, CV_32F, 1 / 255.0);
  cv::GaussianBlur(light.mul(weight), local, {0, 0}, sigma_);
  cv::GaussianBlur(weight, norm, {0, 0}, sigma_);
  s.excess = light - local / cv::max(norm, 1e-3f);
  return s;
}

cv::Mat1b HighlightReference::standing_out(const cv::Mat3b& texture,
                                           const cv::Mat1b& visible) const {
  const Standout s = standout(texture, visible);
  cv::Mat1b out(s.skin.size(), uchar(0));
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x)
      if (measured_(y, x) && s.skin(y, x) && s.excess(y, x) > threshold_(y, x)) out(y, x) = 255;
  return out;
}

double HighlightReference::share(const cv::Mat3b& texture, const cv::Mat1b& visible) const {
  const Standout s = standout(texture, visible);
  long counted = 0, out = 0;
  for (int y = 0; y < s.skin.rows; ++y)
    for (int x = 0; x < s.skin.cols; ++x)
      if (measured_(y, x) && s.skin(y, x)) {
        ++counted;
        out += s.excess(y, x) > threshold_(y, x);
      }
  return counted == 0 ? kNaN : double(out) / counted;
}

}  // namespace persona::eval
