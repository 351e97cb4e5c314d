// Replays every fuzz seed (corpus/TARGET/) and every input a fuzzer crashed on
// (regressions/TARGET/) through the fuzz targets' own code: each must end in a result or a
// std::runtime_error, and the seeds named valid_* must be accepted (so the corpus keeps
// reaching past the first checks).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "fuzz_inputs.hpp"

namespace {

namespace fs = std::filesystem;
using Target = int (*)(const std::uint8_t*, std::size_t);

std::vector<fs::path> inputs(const std::string& target) {
  std::vector<fs::path> files;
  for (const char* dir : {"corpus", "regressions"}) {
    const fs::path d = fs::path(PERSONA_FUZZ_DIR) / dir / target;
    if (fs::is_directory(d))
      for (const auto& e : fs::directory_iterator(d))
        if (e.is_regular_file() && e.path().filename() != ".gitkeep") files.push_back(e.path());
  }
  return files;
}

void replay(const std::string& target, Target run) {
  const std::vector<fs::path> files = inputs(target);
  REQUIRE(!files.empty());
  for (const fs::path& p : files) {
    INFO(p.string());
    std::ifstream in(p, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    int accepted = 0;
    CHECK_NOTHROW(accepted =
                      run(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()));
    if (p.filename().string().rfind("valid_", 0) == 0) CHECK(accepted > 0);
  }
}

}  // namespace

TEST_CASE("fuzz corpus: model files end in a model or a refusal", "[fuzz]") {
  replay("model_file", persona::fuzz::model_file);
}

TEST_CASE("fuzz corpus: configuration text ends in a configuration or a refusal", "[fuzz]") {
  replay("config", persona::fuzz::config);
}

TEST_CASE("fuzz corpus: media files end in frames or a refusal", "[fuzz]") {
  replay("media", persona::fuzz::media);
}
