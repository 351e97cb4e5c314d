// `persona run` refuses bad models and bad configuration before any output exists, naming
// the file or the key (the reader itself: tests/core/test_model_file.cpp, test_config.cpp).
#include <catch2/catch.hpp>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>

#include <zlib.h>
#include <opencv2/core.hpp>

#include "tests/support/command.hpp"

using namespace persona::test;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

const fs::path kModels = PERSONA_TEST_MODELS_DIR;
const std::string kClip = std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4";

// Exit 1 with `message` and no output file.
void refused(const fs::path& dir, const std::string& args, const std::string& message) {
  const std::string out = (dir / "out.mp4").string();
  const CommandResult r =
      run_command(persona_cmd("run -i '" + kClip + "' -o '" + out + "' " + args));
  INFO(args << ": " << r.output);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains(message));
  CHECK_FALSE(fs::exists(out));
}

template <class T>
T read_at(const std::string& s, size_t at) {
  T v;
  std::memcpy(&v, s.data() + at, sizeof v);
  return v;
}

template <class T>
void append(std::string& s, T v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof v);
}

// The same model as format 1 wrote it: the payload without each photo's frontalized image
// and visibility (the two arrays after its angles), framed and checksummed again (layout:
// io/model_file.hpp).
std::string as_format_1(const std::string& file) {
  const auto header = read_at<std::uint32_t>(file, 12);
  size_t at = 16 + header;
  const auto raw_size = read_at<std::uint64_t>(file, at);
  const auto packed_size = read_at<std::uint64_t>(file, at + 8);
  std::string raw(raw_size, '\0');
  uLongf got = raw_size;
  REQUIRE(uncompress(reinterpret_cast<Bytef*>(raw.data()), &got,
                     reinterpret_cast<const Bytef*>(file.data() + at + 16), packed_size) == Z_OK);
  size_t p = 0;
  std::string v1;
  const auto copy = [&](size_t n) { v1.append(raw, p, n), p += n; };
  const auto mat_size = [&](size_t q) {
    const int type = read_at<std::int32_t>(raw, q), rows = read_at<std::int32_t>(raw, q + 4),
              cols = read_at<std::int32_t>(raw, q + 8);
    return 12 + size_t(rows) * size_t(cols) * CV_ELEM_SIZE(type);
  };
  const auto points = [&] { return 4 + 8 * size_t(read_at<std::uint32_t>(raw, p)); };
  for (int k = 0; k < 3; ++k) copy(mat_size(p));  // mask, mean depth, albedo
  copy(points());
  for (int k = 0; k < 5; ++k) copy(mat_size(p));  // appearance basis, 4 averages
  const auto photos = read_at<std::uint32_t>(raw, p);
  copy(4);
  for (std::uint32_t i = 0; i < photos; ++i) {
    copy(8 + read_at<std::uint64_t>(raw, p));  // source
    copy(mat_size(p));                         // texture
    copy(mat_size(p));                         // visible
    copy(points());
    copy(mat_size(p));  // flow
    copy(12);           // angles
    p += mat_size(p);   // frontal
    p += mat_size(p);   // frontal_visible
  }
  REQUIRE(p == raw.size());
  uLongf packed_v1 = compressBound(v1.size());
  std::string packed(packed_v1, '\0');
  REQUIRE(compress(reinterpret_cast<Bytef*>(packed.data()), &packed_v1,
                   reinterpret_cast<const Bytef*>(v1.data()), v1.size()) == Z_OK);
  packed.resize(packed_v1);
  std::string out = file.substr(0, 16 + header);
  out[8] = 1;  // the format version
  append<std::uint64_t>(out, v1.size());
  append<std::uint64_t>(out, packed.size());
  out += packed;
  append(out, static_cast<std::uint32_t>(
                  crc32(0, reinterpret_cast<const Bytef*>(out.data()), out.size())));
  return out;
}

}  // namespace

TEST_CASE("bad models: truncated, bit-flipped, foreign and future puppets are refused by name",
          "[integration][bad_models]") {
  TempDir dir("bad_models");
  std::ifstream f(kModels / "obama.persona", std::ios::binary);
  const std::string good((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  REQUIRE(good.size() > 1000);
  const std::string driver = " --driver-model '" + (kModels / "aoc.persona").string() + "'";
  const auto puppet_from = [&](const std::string& name, const std::string& bytes) {
    const std::string path = dir / name;
    std::ofstream(path, std::ios::binary) << bytes;
    return "--mode mesh --puppet '" + path + "'" + driver;
  };
  refused(dir.path, puppet_from("cut.persona", good.substr(0, good.size() / 2)),
          "persona: " + dir / "cut.persona" + ": ");
  refused(dir.path, puppet_from("cut.persona", good.substr(0, good.size() / 2)), "truncated");
  std::string flipped = good;
  flipped[good.size() / 2] = static_cast<char>(flipped[good.size() / 2] ^ 0x10);
  refused(dir.path, puppet_from("flipped.persona", flipped),
          "persona: " + dir / "flipped.persona" + ": corrupt model (checksum mismatch)");
  refused(dir.path, puppet_from("photo.persona", "\x89PNG\r\n\x1a\n and then some image data"),
          "persona: " + dir / "photo.persona" + ": not a persona model");
  std::string future = good;
  future[8] = 99;  // the format version, the u32 after the magic
  refused(dir.path, puppet_from("future.persona", future),
          "persona: " + dir / "future.persona" + ": model format version 99 is newer");
}

TEST_CASE("bad config: run's keys refused by name: unknown, wrong type, out of range",
          "[integration][bad_models]") {
  TempDir dir("bad_run_config");
  refused(dir.path, "--set run.input_timeout=5", "unknown key 'run.input_timeout'");
  std::ofstream(dir / "bad.toml") << "[run]\ninput_timeout_s = \"soon\"\n";
  refused(dir.path, "--config '" + dir / "bad.toml" + "'", "bad.toml:2");
  refused(dir.path, "--config '" + dir / "bad.toml" + "'", "run.input_timeout_s");
  refused(dir.path, "--set run.input_timeout_s=-1", "run.input_timeout_s");
  refused(dir.path, "--set run.input_timeout_s=-1", "out of range");
}

TEST_CASE("bad output: a model is never renamed over a device", "[integration][bad_models]") {
  const std::string stills = std::string(PERSONA_SAMPLES_DIR) + "/stills";
  const CommandResult r = run_command(persona_cmd("build '" + stills + "' -o /dev/null"));
  INFO(r.output);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("/dev/null: not a regular file; cannot write here"));
  CHECK(fs::is_character_file("/dev/null"));
}

TEST_CASE(
    "old models: a format-1 puppet runs with the neutral texture and is refused by name for "
    "the expression texture",
    "[integration][bad_models]") {
  TempDir dir("old_models");
  std::ifstream f(kModels / "obama.persona", std::ios::binary);
  const std::string good((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  const std::string old = dir / "format1.persona";
  std::ofstream(old, std::ios::binary) << as_format_1(good);
  const std::string args =
      "--puppet '" + old + "' --driver-model '" + (kModels / "aoc.persona").string() + "' ";
  const std::string out = dir / "out.mp4";
  const CommandResult ok =
      run_command(persona_cmd("run -i '" + kClip + "' -o '" + out + "' " + args));
  INFO(ok.output);
  CHECK(ok.exit_code == 0);
  CHECK(fs::exists(out));
  fs::remove(out);
  refused(
      dir.path, args + "--set texture.mode=expression",
      "persona: " + old + ": texture: the expression mode needs the model's frontalized photos");
}
