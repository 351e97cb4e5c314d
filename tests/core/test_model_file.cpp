#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <random>

#include "face/landmarks.hpp"
#include "io/model_file.hpp"

using namespace persona;
using Catch::Matchers::Contains;

namespace {

std::filesystem::path temp_file(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("persona_test_" + name);
}

PersonaModel random_model(int photos) {
  std::mt19937 rng(3);
  PersonaModel m;
  m.grid.width = 50;
  m.grid.height = 60;
  m.grid.px_per_cm = 3.0;
  m.grid.origin_u = 24.5;
  m.grid.origin_v = 31.25;
  const cv::Size s = m.grid.size();
  auto fill = [&](cv::Mat& mat) { cv::randu(mat, 0, 255); };
  m.mask.create(s);
  fill(m.mask);
  m.mean_depth.create(s);
  cv::randn(m.mean_depth, 2, 3);
  m.albedo.create(s);
  cv::randu(m.albedo, 0, 1);
  for (int i = 0; i < kLandmarks; ++i) m.mean_fiducials.emplace_back(i * 0.5f, 60 - i * 0.25f);
  m.appearance_basis.create(4, s.area());
  cv::randn(m.appearance_basis, 0, 1);
  m.singular_values = {100.f, 10.f, 5.f, 2.5f, 1.f};
  m.conditioning = 0.25;
  m.shape_from_photos = 0.375;
  for (cv::Mat3b* a :
       {&m.average_frontal, &m.average_tps, &m.average_dense, &m.average_multiscale}) {
    a->create(s);
    fill(*a);
  }
  for (int k = 0; k < photos; ++k) {
    AlignedPhoto p;
    p.source = "clip" + std::to_string(k) + ".mp4#" + std::to_string(k * 7);
    p.texture.create(s);
    fill(p.texture);
    p.visible.create(s);
    fill(p.visible);
    p.fiducials = m.mean_fiducials;
    p.fiducials[k % kLandmarks].x += 1.25f;
    cv::Mat2f flow(s);
    cv::randn(flow, 0, 2);
    flow.convertTo(p.flow, CV_16FC2);
    p.angles = {10.f * k, -3.f, 1.5f};
    p.frontal.create(s);
    fill(p.frontal);
    p.frontal_visible.create(s);
    fill(p.frontal_visible);
    m.photos.push_back(p);
  }
  m.rejected = {{"no face", 3}, {"bad fit", 1}};
  m.params = "[tps]\nlambda = 10.0\n";
  return m;
}

bool same(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() &&
         std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

std::string read_bytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const std::filesystem::path& p, const std::string& b) {
  std::ofstream(p, std::ios::binary | std::ios::trunc)
      .write(b.data(), static_cast<std::streamsize>(b.size()));
}

}  // namespace

TEST_CASE("model file: the round trip is exact", "[model_file]") {
  const PersonaModel m = random_model(5);
  const auto path = temp_file("roundtrip.persona");
  io::write_model(m, path);
  const PersonaModel r = io::read_model(path);
  CHECK(r.grid.width == m.grid.width);
  CHECK(r.grid.height == m.grid.height);
  CHECK(r.grid.px_per_cm == m.grid.px_per_cm);
  CHECK(r.grid.origin_u == m.grid.origin_u);
  CHECK(r.grid.origin_v == m.grid.origin_v);
  CHECK(same(r.mask, m.mask));
  CHECK(same(r.mean_depth, m.mean_depth));
  CHECK(same(r.albedo, m.albedo));
  CHECK(r.mean_fiducials == m.mean_fiducials);
  CHECK(same(r.appearance_basis, m.appearance_basis));
  CHECK(r.singular_values == m.singular_values);
  CHECK(r.conditioning == m.conditioning);
  CHECK(r.shape_from_photos == m.shape_from_photos);
  CHECK(same(r.average_frontal, m.average_frontal));
  CHECK(same(r.average_tps, m.average_tps));
  CHECK(same(r.average_dense, m.average_dense));
  CHECK(same(r.average_multiscale, m.average_multiscale));
  CHECK(r.rejected == m.rejected);
  CHECK(r.params == m.params);
  REQUIRE(r.photos.size() == m.photos.size());
  for (size_t k = 0; k < m.photos.size(); ++k) {
    CHECK(r.photos[k].source == m.photos[k].source);
    CHECK(same(r.photos[k].texture, m.photos[k].texture));
    CHECK(same(r.photos[k].visible, m.photos[k].visible));
    CHECK(r.photos[k].fiducials == m.photos[k].fiducials);
    CHECK(same(r.photos[k].flow, m.photos[k].flow));
    CHECK(r.photos[k].angles == m.photos[k].angles);
    CHECK(same(r.photos[k].frontal, m.photos[k].frontal));
    CHECK(same(r.photos[k].frontal_visible, m.photos[k].frontal_visible));
  }
  // Writing leaves no temporary file behind.
  for (const auto& e : std::filesystem::directory_iterator(path.parent_path()))
    CHECK(e.path().filename().string().find(".persona_test_roundtrip.persona.tmp") ==
          std::string::npos);
  std::filesystem::remove(path);
}

TEST_CASE("model file: damaged, foreign and future files are refused saying which",
          "[model_file]") {
  const auto good = temp_file("good.persona");
  const auto bad = temp_file("bad.persona");
  io::write_model(random_model(2), good);
  const std::string bytes = read_bytes(good);

  SECTION("truncated anywhere") {
    for (size_t cut : {size_t{4}, size_t{20}, bytes.size() / 2, bytes.size() - 1}) {
      write_bytes(bad, bytes.substr(0, cut));
      INFO("cut at " << cut);
      CHECK_THROWS_WITH(
          io::read_model(bad),
          Contains(bad.string()) && (Contains("truncated") || Contains("not a persona model")));
    }
    write_bytes(bad, bytes.substr(0, bytes.size() / 2));
    CHECK_THROWS_WITH(io::read_model(bad), Contains("truncated"));
  }
  SECTION("bit-flipped") {
    for (size_t at : {bytes.size() / 3, bytes.size() / 2, bytes.size() - 10}) {
      std::string flipped = bytes;
      flipped[at] = static_cast<char>(flipped[at] ^ 0x10);
      write_bytes(bad, flipped);
      INFO("flipped byte " << at);
      CHECK_THROWS_WITH(io::read_model(bad), Contains(bad.string()) && Contains("corrupt"));
    }
  }
  SECTION("foreign") {
    write_bytes(bad, "\x89PNG\r\n\x1a\n and then some image data");
    CHECK_THROWS_WITH(io::read_model(bad), Contains("not a persona model"));
    write_bytes(bad, "");
    CHECK_THROWS_WITH(io::read_model(bad), Contains("not a persona model"));
  }
  SECTION("future version") {
    std::string future = bytes;
    future[8] = 99;  // the u32 after the magic
    write_bytes(bad, future);
    CHECK_THROWS_WITH(io::read_model(bad), Contains("version 99 is newer"));
  }
  SECTION("missing") {
    CHECK_THROWS_WITH(io::read_model(temp_file("absent.persona")), Contains("cannot open"));
  }
  SECTION("an appearance subspace no build makes") {
    // Consistent and checksummed, but of a rank the run's fit is not made for.
    PersonaModel m = random_model(2);
    for (int rank : {0, kMaxAppearanceRank + 1}) {
      m.appearance_basis = cv::Mat1f::zeros(rank, m.grid.width * m.grid.height);
      io::write_model(m, bad);
      INFO("rank " << rank);
      CHECK_THROWS_WITH(io::read_model(bad), Contains(bad.string()) &&
                                                 Contains("corrupt model (appearance rank " +
                                                          std::to_string(rank) + ")"));
    }
  }
  std::filesystem::remove(good);
  std::filesystem::remove(bad);
}
