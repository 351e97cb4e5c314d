// The driver-model cache key: what a model depends on, and only that.
#include <catch2/catch.hpp>

#include "config/config.hpp"
#include "io/model_cache.hpp"

using namespace persona;

TEST_CASE("driver cache: the key follows the build's parameters, not the run's", "[cache]") {
  const std::string clip = PERSONA_SAMPLES_DIR "/aoc/aoc.mp4";
  const Config base = Config::load_default();
  const auto key = [&](const char* assignment, const std::string& input) {
    Config c = base;
    if (*assignment) c.set(assignment);
    return io::driver_cache_path(input, c);
  };
  for (const std::string& input : {clip, std::string("/dev/video7")}) {
    INFO(input);
    const auto plain = key("", input);
    // Online stages and tools: the same model.
    CHECK(key("render.feather_px=3.0", input) == plain);
    CHECK(key("driver_flow.sor_iterations=4", input) == plain);
    CHECK(key("transfer.rof_tolerance=0.001", input) == plain);
    CHECK(key("encode.crf=30", input) == plain);
    // What the build reads: another model.
    CHECK(key("detect.max_angle_deg=30.0", input) != plain);
    CHECK(key("collection_flow.alpha=15.0", input) != plain);
    CHECK(key("texture.levels=4", input) != plain);
  }
}
