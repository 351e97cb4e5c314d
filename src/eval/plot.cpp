#include "eval/plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

namespace persona::eval {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
const cv::Scalar kInk{30, 30, 30}, kGrid{225, 225, 225};

std::string tick_label(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", std::abs(v) < 1e-12 ? 0.0 : v);
  return buf;
}

void text(cv::Mat3b& img, const std::string& s, cv::Point at, double scale, int align = 0,
          const cv::Scalar& colour = kInk) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, 1, &base);
  at.x -= align == 0 ? 0 : (align == 1 ? sz.width / 2 : sz.width);
  cv::putText(img, s, at, kFont, scale, colour, 1, cv::LINE_AA);
}

/// Plot area and axes: frame, grid lines at the ticks, tick labels, axis titles, title.
struct Axes {
  cv::Rect area;
  double x0, x1, y0, y1;
  cv::Point2d to_px(double x, double y) const {
    return {area.x + (x - x0) / (x1 - x0) * area.width,
            area.y + area.height - (y - y0) / (y1 - y0) * area.height};
  }
};

Axes draw_axes(cv::Mat3b& img, const std::string& title, const std::string& x_label,
               const std::string& y_label, double x0, double x1, double y0, double y1,
               bool x_ticks) {
  const auto yt = nice_ticks(y0, y1);
  y0 = std::min(y0, yt.front()), y1 = std::max(y1, yt.back());
  Axes a{cv::Rect(70, 40, img.cols - 90, img.rows - 95), x0, x1, y0, y1};
  for (double t : yt) {
    const cv::Point2d p = a.to_px(x0, t);
    cv::line(img, {a.area.x, int(p.y)}, {a.area.br().x, int(p.y)}, kGrid, 1);
    text(img, tick_label(t), {a.area.x - 6, int(p.y) + 4}, 0.4, 2);
  }
  if (x_ticks)
    for (double t : nice_ticks(x0, x1, 10)) {
      if (t < x0 || t > x1) continue;
      const cv::Point2d p = a.to_px(t, y0);
      cv::line(img, {int(p.x), a.area.y}, {int(p.x), a.area.br().y}, kGrid, 1);
      text(img, tick_label(t), {int(p.x), a.area.br().y + 16}, 0.4, 1);
    }
  cv::rectangle(img, a.area, kInk, 1);
  text(img, title, {img.cols / 2, 24}, 0.6, 1);
  text(img, x_label, {a.area.x + a.area.width / 2, img.rows - 12}, 0.45, 1);
  // Vertical y title: drawn horizontally, then rotated into place.
  int base = 0;
  const cv::Size sz = cv::getTextSize(y_label, kFont, 0.45, 1, &base);
  cv::Mat3b label(sz.height + base + 4, sz.width + 4, cv::Vec3b(255, 255, 255));
  cv::putText(label, y_label, {2, sz.height + 2}, kFont, 0.45, kInk, 1, cv::LINE_AA);
  cv::rotate(label, label, cv::ROTATE_90_COUNTERCLOCKWISE);
  const int ly = std::max(0, a.area.y + a.area.height / 2 - label.rows / 2);
  if (ly + label.rows <= img.rows && label.cols + 4 <= img.cols)
    label.copyTo(img(cv::Rect(4, ly, label.cols, label.rows)));
  return a;
}

void draw_legend(cv::Mat3b& img, const Axes& a, const std::vector<std::string>& labels,
                 const std::vector<cv::Scalar>& colours, const std::vector<bool>& dashed) {
  int w = 0;
  for (const auto& l : labels) {
    int base = 0;
    w = std::max(w, cv::getTextSize(l, kFont, 0.42, 1, &base).width);
  }
  const cv::Rect box(a.area.br().x - w - 52, a.area.y + 6, w + 46, 18 * int(labels.size()) + 8);
  cv::rectangle(img, box, {255, 255, 255}, cv::FILLED);
  cv::rectangle(img, box, kGrid, 1);
  for (size_t i = 0; i < labels.size(); ++i) {
    const int y = box.y + 14 + 18 * int(i);
    const cv::Point p0(box.x + 6, y - 4), p1(box.x + 32, y - 4);
    if (dashed[i]) {
      for (int x = p0.x; x < p1.x; x += 8)
        cv::line(img, {x, p0.y}, {std::min(x + 4, p1.x), p0.y}, colours[i], 2, cv::LINE_AA);
    } else {
      cv::line(img, p0, p1, colours[i], 2, cv::LINE_AA);
    }
    text(img, labels[i], {box.x + 38, y}, 0.42);
  }
}

}  // namespace

std::vector<double> nice_ticks(double lo, double hi, int target) {
  if (!(hi > lo)) hi = lo + 1;
  const double raw = (hi - lo) / std::max(1, target);
  const double mag = std::pow(10, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  std::vector<double> t;
  // Multiples of the step, not a running sum, so 0.6 is 0.6 and not 0.6000000000000001.
  for (double k = std::floor(lo / step); k * step <= hi + step * 0.999; ++k) t.push_back(k * step);
  return t;
}

cv::Mat3b draw_line_chart(const LineChart& c) {
  cv::Mat3b img(c.size, cv::Vec3b(255, 255, 255));
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const auto& s : c.series)
    for (size_t i = 0; i < s.x.size(); ++i)
      if (std::isfinite(s.y[i])) {
        x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]);
        y0 = std::min(y0, s.y[i]), y1 = std::max(y1, s.y[i]);
      }
  if (!std::isfinite(x0)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (x1 <= x0) x1 = x0 + 1;
  const double pad = y1 > y0 ? 0.05 * (y1 - y0) : 1;
  const Axes a = draw_axes(img, c.title, c.x_label, c.y_label, x0, x1, y0 - pad, y1 + pad, true);
  std::vector<std::string> labels;
  std::vector<cv::Scalar> colours;
  std::vector<bool> dashed;
  for (const auto& s : c.series) {
    cv::Point2d prev;
    bool have = false;
    int step = 0;
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i])) {
        have = false;
        continue;
      }
      const cv::Point2d p = a.to_px(s.x[i], s.y[i]);
      // Dashed: every other segment, so it shows over a solid line of the same data.
      if (have && (!s.dashed || (step++ / 2) % 2 == 0))
        cv::line(img, prev, p, s.colour, s.dashed ? 2 : 1, cv::LINE_AA);
      prev = p, have = true;
    }
    labels.push_back(s.label), colours.push_back(s.colour), dashed.push_back(s.dashed);
  }
  draw_legend(img, a, labels, colours, dashed);
  return img;
}

cv::Mat3b draw_bar_chart(const BarChart& c) {
  cv::Mat3b img(c.size, cv::Vec3b(255, 255, 255));
  double y1 = 0;
  for (const auto& g : c.values)
    for (double v : g)
      if (std::isfinite(v)) y1 = std::max(y1, v);
  if (y1 <= 0) y1 = 1;
  const double n = std::max<size_t>(1, c.categories.size());
  const Axes a =
      draw_axes(img, c.title, "", c.y_label, 0, n, 0, y1 * 1.35, false);  // room for the legend
  const double group = a.area.width / n;
  const int bars = std::max<int>(1, c.bar_labels.size());
  const double bw = 0.7 * group / bars;
  for (size_t g = 0; g < c.categories.size(); ++g) {
    const double gx = a.area.x + g * group + 0.15 * group;
    for (int b = 0; b < bars && b < int(c.values[g].size()); ++b) {
      const double v = c.values[g][b];
      if (!std::isfinite(v)) continue;
      const cv::Point2d top = a.to_px(0, v);
      const cv::Rect r(int(gx + b * bw), int(top.y), std::max(1, int(bw) - 2),
                       std::max(1, a.area.br().y - int(top.y)));
      cv::rectangle(img, r, c.bar_colours[b], cv::FILLED);
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.3g", v);
      text(img, buf, {r.x + r.width / 2, r.y - 4}, 0.35, 1);
    }
    text(img, c.categories[g], {int(gx + 0.35 * group), a.area.br().y + 18}, 0.45, 1);
  }
  draw_legend(img, a, c.bar_labels, c.bar_colours, std::vector<bool>(c.bar_labels.size(), false));
  return img;
}

}  // namespace persona::eval
