// Writes the smallest sensible persona model, an 8x10 grid with one photo, as the seed of
// the model_file fuzz target: `fuzz_make_seed_model OUT.persona` (see corpus/README.md).
#include <cstdio>
#include <exception>

#include "face/landmarks.hpp"
#include "io/model_file.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT.persona\n", argv[0]);
    return 1;
  }
  using namespace persona;
  PersonaModel m;
  m.grid.width = 8;
  m.grid.height = 10;
  m.grid.px_per_cm = 0.5;
  m.grid.origin_u = 3.5;
  m.grid.origin_v = 4.5;
  const cv::Size s = m.grid.size();
  m.mask = cv::Mat1b(s, 255);
  m.mean_depth = cv::Mat1f(s, 2.f);
  m.albedo = cv::Mat1f(s, 0.5f);
  for (int i = 0; i < kLandmarks; ++i) m.mean_fiducials.emplace_back(i % 8, i % 10);
  m.appearance_basis = cv::Mat1f(4, s.area(), 0.25f);
  m.singular_values = {4.f, 3.f, 2.f, 1.f, 0.5f};
  m.conditioning = 0.25;
  m.shape_from_photos = 0.5;
  for (cv::Mat3b* a : {&m.average_frontal, &m.average_tps, &m.average_dense, &m.average_multiscale})
    *a = cv::Mat3b(s, cv::Vec3b(90, 120, 160));
  AlignedPhoto p;
  p.source = "seed.png";
  p.texture = cv::Mat3b(s, cv::Vec3b(90, 120, 160));
  p.visible = cv::Mat1b(s, 255);
  p.fiducials = m.mean_fiducials;
  cv::Mat2f(s, cv::Vec2f(0.5f, -0.5f)).convertTo(p.flow, CV_16FC2);
  p.angles = {5.f, -2.f, 1.f};
  p.frontal = cv::Mat3b(s, cv::Vec3b(80, 110, 150));
  p.frontal_visible = cv::Mat1b(s, 255);
  m.photos.push_back(p);
  m.rejected = {{"no face", 1}};
  m.params = "[tps]\nlambda = 10.0\n";
  try {
    io::write_model(m, argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
