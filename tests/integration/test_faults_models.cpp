// Ctrl-C while `persona run` builds the driver's model from the clip (the cache): exit 130
// promptly, the old output untouched, and the cache holds complete models only.
#include <catch2/catch.hpp>

#include <fstream>
#include <iterator>

#include "tests/support/command.hpp"

using namespace persona::test;
namespace fs = std::filesystem;

namespace {

const fs::path kModels = PERSONA_TEST_MODELS_DIR;
const std::string kClip = std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4";

std::string file_bytes(const fs::path& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

}  // namespace

TEST_CASE("faults: SIGINT while run builds the driver's model: nothing half-written",
          "[integration][faults]") {
  TempDir dir("faults_model");
  const std::string out = dir / "out.mp4", err = dir / "err", cache = dir / "cache";
  const std::string old = "an older output, 29 bytes...\n";
  std::ofstream(out) << old;
  const int rc =
      sh("XDG_CACHE_HOME='" + cache + "' " +
         persona_cmd("run --mode mesh --puppet '" + (kModels / "obama.persona").string() +
                     "' -i '" + kClip + "' -o '" + out + "' 2>'" + err + "'") +
         " & pid=$!; for i in $(seq 600); do grep -q \"building the driver's model\" '" + err +
         "' && break; sleep 0.1; done; sleep 0.5; kill -INT $pid; wait $pid");
  const std::string said = file_bytes(err);
  INFO(said);
  REQUIRE(rc == 130);
  REQUIRE(said.find("persona: interrupted; nothing written\n") != std::string::npos);
  REQUIRE(file_bytes(out) == old);
  for (const auto& e :
       fs::recursive_directory_iterator(fs::exists(cache) ? fs::path(cache) : dir.path)) {
    if (!e.is_regular_file()) continue;
    INFO(e.path());
    REQUIRE(e.path().filename().string().find(".tmp-") == std::string::npos);
    REQUIRE(run_command(persona_cmd("inspect '" + e.path().string() + "'")).exit_code == 0);
  }
  for (const auto& e : fs::directory_iterator(dir.path))
    REQUIRE(e.path().filename().string().find(".tmp-") == std::string::npos);
  // The build stops at the signal (it polls the flag while it decodes and between photos and
  // steps) instead of finishing first: half a second into a build of seconds, nothing is cached.
  int cached = 0;
  if (fs::exists(cache))
    for (const auto& e : fs::recursive_directory_iterator(cache))
      cached += e.path().extension() == ".persona";
  CHECK(cached == 0);
}
