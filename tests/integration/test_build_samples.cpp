// The models of the shipped samples, built once by the ctest fixtures build_obama_model and
// build_aoc_model (tests/CMakeLists.txt), checked against the template and against themselves.
#include <catch2/catch.hpp>

#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "config/config.hpp"
#include "face/canonical.hpp"
#include "face/face_template.hpp"
#include "io/model_file.hpp"

using namespace persona;

namespace {

const std::filesystem::path kModels = PERSONA_TEST_MODELS_DIR;

FaceShape template_on(const CanonicalGrid& grid) {
  return template_shape(load_face_template(data_dir() / "template"), grid);
}

double correlation(const cv::Mat1f& a, const cv::Mat1f& b, const cv::Mat1b& mask) {
  cv::Scalar ma, sa, mb, sb;
  cv::meanStdDev(a, ma, sa, mask);
  cv::meanStdDev(b, mb, sb, mask);
  cv::Mat1f prod = (a - ma[0]).mul(b - mb[0]);
  return cv::mean(prod, mask)[0] / (sa[0] * sb[0]);
}

/// Sharpness: variance of the Laplacian of the gray average inside the (eroded) face.
double sharpness(const cv::Mat3b& img, const cv::Mat1b& mask) {
  cv::Mat1b gray;
  cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  cv::Mat1f lap;
  cv::Laplacian(gray, lap, CV_32F, 3);
  cv::Mat1b inner;
  cv::erode(mask, inner, cv::Mat(), cv::Point(-1, -1), 6);
  cv::Scalar m, s;
  cv::meanStdDev(lap, m, s, inner);
  return s[0] * s[0];
}

}  // namespace

TEST_CASE("samples/obama: a model from the 9 cuts, its shape from the photos", "[integration]") {
  const PersonaModel m = io::read_model(kModels / "obama.persona");
  CHECK(m.photos.size() >= 150);
  const FaceShape t = template_on(m.grid);
  double lo, hi;
  cv::minMaxLoc(t.depth, &lo, &hi, nullptr, nullptr, m.mask);
  const double corr = correlation(m.mean_depth, t.depth, m.mask);
  cv::Mat1f diff = m.mean_depth - t.depth;
  const double rms = std::sqrt(cv::mean(diff.mul(diff), m.mask)[0]);
  INFO("depth correlation with the template " << corr << ", RMS difference " << rms << " cm of a "
                                              << hi - lo << " cm range; conditioning "
                                              << m.conditioning);
  CHECK(corr > 0.8);
  CHECK(rms > 0.01 * (hi - lo));  // it comes from the photos, not the template

  const double s_front = sharpness(m.average_frontal, m.mask);
  const double s_tps = sharpness(m.average_tps, m.mask);
  const double s_dense = sharpness(m.average_dense, m.mask);
  INFO("Laplacian variance: frontalized " << s_front << ", TPS " << s_tps << ", dense " << s_dense);
  CHECK(s_tps > s_front);
  CHECK(s_dense > s_tps);
}

TEST_CASE("samples/aoc: a one-session clip builds, leaning on the template", "[integration]") {
  const PersonaModel m = io::read_model(kModels / "aoc.persona");
  CHECK(m.photos.size() >= 20);
  const FaceShape t = template_on(m.grid);
  const double corr = correlation(m.mean_depth, t.depth, m.mask);
  INFO("depth correlation with the template " << corr << "; conditioning " << m.conditioning);
  CHECK(corr > 0.8);
  // One session, one light: the lighting spans less than the nine Obama sessions.
  const PersonaModel obama = io::read_model(kModels / "obama.persona");
  CHECK(m.conditioning < obama.conditioning);
  CHECK(m.shape_from_photos < 0.5);
  CHECK(obama.shape_from_photos == 1.0);
}
