// Charts drawn with OpenCV (no plotting library here): line charts over time and grouped
// bar charts, with axes, ticks, labels and a legend, white background, PNG-ready.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace persona::eval {

struct Series {
  std::string label;
  std::vector<double> x, y;  ///< NaN y leaves a gap
  cv::Scalar colour;
  bool dashed = false;
};

struct LineChart {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  cv::Size size{960, 360};
};
cv::Mat3b draw_line_chart(const LineChart& chart);

struct BarChart {
  std::string title, y_label;
  std::vector<std::string> categories;      ///< one group of bars each
  std::vector<std::string> bar_labels;      ///< one bar per label in each group (legend)
  std::vector<cv::Scalar> bar_colours;      ///< as bar_labels
  std::vector<std::vector<double>> values;  ///< [category][bar]
  cv::Size size{960, 360};
};
cv::Mat3b draw_bar_chart(const BarChart& chart);

/// "Nice" tick positions (1, 2, 5 x 10^k steps) covering [lo, hi].
std::vector<double> nice_ticks(double lo, double hi, int target = 6);

/// Colours that stay apart in print (BGR).
namespace palette {
inline const cv::Scalar kBlue{180, 110, 30}, kOrange{20, 130, 245}, kGreen{60, 160, 40},
    kRed{50, 40, 210}, kPurple{170, 80, 140}, kGray{120, 120, 120};
}

}  // namespace persona::eval
