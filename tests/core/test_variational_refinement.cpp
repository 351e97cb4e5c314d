#include <catch2/catch.hpp>

#include <cmath>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "flow/variational_refinement.hpp"
#include "synthetic_face.hpp"

using namespace persona;

namespace {

// A known smooth field (px): a bulge and a shear, about a pixel and a half at most.
cv::Mat2f known_field(cv::Size size) {
  cv::Mat2f f(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const float dx = (x - 0.45f * size.width) / size.width,
                  dy = (y - 0.55f * size.height) / size.height;
      const float bump = std::exp(-(dx * dx + dy * dy) / 0.04f);
      f(y, x) = cv::Vec2f(1.5f * bump + 0.3f * dy, -1.2f * bump + 0.2f * dx);
    }
  return f;
}

// `image` moved by the field: moved(x + field(x)) = image(x), to first order in the field's
// gradient (moved(y) = image(y - field(y))).
cv::Mat move_by(const cv::Mat& image, const cv::Mat2f& field) {
  cv::Mat2f map(field.size());
  for (int y = 0; y < map.rows; ++y)
    for (int x = 0; x < map.cols; ++x) map(y, x) = cv::Vec2f(x, y) - field(y, x);
  cv::Mat out;
  cv::remap(image, out, map, cv::noArray(), cv::INTER_CUBIC, cv::BORDER_REPLICATE);
  return out;
}

double mean_error(const cv::Mat2f& a, const cv::Mat2f& b) {
  double sum = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x) sum += cv::norm(a(y, x) - b(y, x));
  return sum / a.total();
}

// Ours and OpenCV's VariationalRefinement on the same input, with the same parameters.
struct Both {
  cv::Mat2f ours, opencv;
};

Both refine_both(const cv::Mat& from, const cv::Mat& to, const cv::Mat2f& init,
                 const VariationalParams& p) {
  Both r{init.clone(), init.clone()};
  VariationalRefinement(p).refine(from, to, r.ours);
  const cv::Ptr<cv::VariationalRefinement> cv_refine = cv::VariationalRefinement::create();
  cv_refine->setAlpha(p.alpha);
  cv_refine->setDelta(p.delta);
  cv_refine->setGamma(p.gamma);
  cv_refine->setFixedPointIterations(p.fixed_point_iterations);
  cv_refine->setSorIterations(p.sor_iterations);
  cv_refine->setOmega(p.omega);
  cv_refine->calc(from, to, r.opencv);
  return r;
}

}  // namespace

TEST_CASE("variational refinement: a known smooth field is recovered, as OpenCV's recovers it",
          "[variational_refinement]") {
  // The synthetic face's texture at the driver flow's half-size grid (97 x 122) and at an
  // even width, 8-bit and float, with the project's and OpenCV's default weights.
  cv::Mat1b texture8;
  cv::cvtColor(test::grid_texture({194, 244}), texture8, cv::COLOR_BGR2GRAY);
  cv::Mat1f texture;
  texture8.convertTo(texture, CV_32F);
  for (const cv::Size size : {cv::Size(97, 122), cv::Size(96, 121)}) {
    cv::Mat1f from;
    cv::resize(texture, from, size, 0, 0, cv::INTER_AREA);
    const cv::Mat2f field = known_field(size);
    const cv::Mat to = move_by(from, field);
    // Started where the fiducials' TPS leaves the driver flow (within a fraction of a pixel:
    // 70 % of the field), and at the field itself (where it must stay).
    const cv::Mat2f near = 0.7f * field;
    for (const VariationalParams p : {VariationalParams{20, 10, 10, 5, 5}, VariationalParams{}}) {
      for (const bool as_float : {false, true}) {
        cv::Mat a = from, b = to;
        if (!as_float) from.convertTo(a, CV_8U), to.convertTo(b, CV_8U);
        const Both r = refine_both(a, b, near, p);
        const double before = mean_error(near, field), ours = mean_error(r.ours, field),
                     opencv = mean_error(r.opencv, field);
        INFO(size << " delta " << p.delta << (as_float ? " float" : " 8-bit") << ": mean error "
                  << before << " px at the start, " << ours << " ours, " << opencv << " OpenCV's");
        CHECK(ours < 0.6 * before);
        Both at_field = refine_both(a, b, field, p);
        CHECK(mean_error(at_field.ours, field) < 0.03);
        // The same flow as OpenCV's, to within rounding: the same energy, discretisation and
        // iterations, its divisions made as multiplications by inverses.
        const double worst = cv::norm(r.ours.reshape(1), r.opencv.reshape(1), cv::NORM_INF);
        INFO("largest difference to OpenCV's flow " << worst << " px");
        CHECK(worst < 1e-5);
        CHECK(std::abs(ours - opencv) < 1e-6);
        CHECK(cv::norm(at_field.ours.reshape(1), at_field.opencv.reshape(1), cv::NORM_INF) < 1e-5);
      }
    }
  }
}

TEST_CASE("variational refinement: images that already match leave the flow alone",
          "[variational_refinement]") {
  cv::Mat1b texture, from;
  cv::cvtColor(test::grid_texture({194, 244}), texture, cv::COLOR_BGR2GRAY);
  cv::resize(texture, from, {97, 122}, 0, 0, cv::INTER_AREA);
  cv::Mat2f flow(from.size(), cv::Vec2f(0, 0));
  VariationalRefinement({20, 10, 10, 5, 5}).refine(from, from, flow);
  CHECK(cv::norm(flow.reshape(1), cv::NORM_INF) < 1e-6);
}

TEST_CASE("variational refinement: mismatched inputs are refused", "[variational_refinement]") {
  VariationalRefinement refine({});
  cv::Mat2f flow(10, 12, cv::Vec2f(0, 0));
  const cv::Mat1b a(10, 12, uchar(0)), wrong_size(10, 11, uchar(0));
  const cv::Mat1f as_float(10, 12, 0.f);
  const cv::Mat3b colour(10, 12, cv::Vec3b(0, 0, 0));
  CHECK_THROWS_AS(refine.refine(a, wrong_size, flow), std::invalid_argument);
  CHECK_THROWS_AS(refine.refine(a, as_float, flow), std::invalid_argument);
  CHECK_THROWS_AS(refine.refine(colour, colour, flow), std::invalid_argument);
  cv::Mat2f tiny(1, 12, cv::Vec2f(0, 0));
  CHECK_THROWS_AS(refine.refine(a.row(0), a.row(0), tiny), std::invalid_argument);
  CHECK_NOTHROW(refine.refine(a, a, flow));
}
