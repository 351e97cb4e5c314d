// Replays the per-frame fuzz target's seeds (corpus/frame/) and every input it crashed on
// (regressions/frame/) through its own code: each must end in frames or a clear error, and
// the seeds named valid_* must come out whole, with a puppet face. Needs the sample models of the
// main build.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "frame_input.hpp"

namespace fs = std::filesystem;

TEST_CASE("fuzz corpus: streams through the per-frame stages end in frames or a clear error",
          "[fuzz][integration]") {
  std::vector<fs::path> files;
  for (const char* dir : {"corpus", "regressions"}) {
    const fs::path d = fs::path(PERSONA_FUZZ_DIR) / dir / "frame";
    if (fs::is_directory(d))
      for (const auto& e : fs::directory_iterator(d))
        if (e.is_regular_file() && e.path().filename() != ".gitkeep") files.push_back(e.path());
  }
  REQUIRE(files.size() >= 12);
  for (const fs::path& p : files) {
    INFO(p.string());
    std::ifstream in(p, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const auto* data = reinterpret_cast<const std::uint8_t*>(bytes.data());
    int frames = 0, puppet = 0;
    CHECK_NOTHROW(frames = persona::fuzz::frame(data, bytes.size(), &puppet));
    // The seeds reach the whole path: every frame out, and a puppet face on some.
    if (p.filename().string().rfind("valid_", 0) == 0) {
      CHECK(frames ==
            static_cast<int>(persona::fuzz::decode_stream(data, bytes.size()).frames.size()));
      CHECK(puppet > 0);
    }
  }
}
