// persona bench --quick as scripts use it: exit status and the documented JSON keys. The
// figures themselves are not checked: speed is measured by people on a quiet machine.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>
#include <nlohmann/json.hpp>

#include "tests/support/command.hpp"

using namespace persona::test;
namespace fs = std::filesystem;

TEST_CASE("persona bench --quick writes every documented figure", "[integration][bench]") {
  const fs::path models = PERSONA_TEST_MODELS_DIR;
  const fs::path dir = fresh_dir("bench"), json = dir / "bench.json";
  const auto r = run_command(persona_cmd("bench --quick --runs 1 --puppet '" +
                                         (models / "obama.persona").string() +
                                         "' --driver-model '" + (models / "aoc.persona").string() +
                                         "' --json '" + json.string() + "'"));
  INFO(r.output);
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(std::ifstream(json));
  fs::remove_all(dir);
  for (const char* key :
       {"/load_average/start", "/load_average/end", "/paper/mesh_ms", "/paper/rof_ms",
        "/paper/texture_ms", "/targets/online_ms", "/targets/texture_render_ms",
        "/stages/online/median_ms", "/stages/online/p99_ms"}) {
    INFO(key);
    CHECK(j.at(nlohmann::json::json_pointer(key)).is_number());
  }
  CHECK(j["build"].empty());           // both models were given: nothing built, nothing timed
  CHECK(j["stages"]["frames"] == 20);  // bench.quick_frames
  CHECK(j["stages"]["threads"] == 1);
  for (const char* stage : {"track", "pose", "driver_flow", "transfer", "texture", "relight", "render"}) {
    INFO(stage);
    CHECK(j["stages"]["per_stage"][stage]["median_ms"].get<double>() > 0);
    CHECK(j["stages"]["per_stage"][stage]["p99_ms"].is_number());
  }
  CHECK(j["stages"]["texture_render"]["median_ms"].get<double>() > 0);
  for (const char* clip : {"sd", "vga", "hd"}) {
    INFO(clip);
    const auto& e = j["end_to_end"][clip];
    CHECK(e["frames"] == 20);
    for (const char* key : {"fps", "seconds", "ffmpeg_seconds", "ratio_to_ffmpeg"})
      CHECK(e[key].get<double>() > 0);
    for (const char* p : {"p50", "p95", "p99"}) CHECK(e["latency_ms"][p].is_number());
  }
  CHECK(j["end_to_end"]["hd"]["width"] == 1280);
  CHECK(j["end_to_end"]["sd"]["width"] == 512);
  CHECK(j["end_to_end"]["vga"]["width"] == 640);
  CHECK(j["end_to_end"]["vga"]["height"] == 480);
}
