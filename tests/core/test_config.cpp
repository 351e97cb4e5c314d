#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "config/config.hpp"

using Catch::Matchers::Contains;
using persona::Config;

namespace {
const char* kSchema = R"(
[tps]
lambda = 10.0
[build]
max_frames_per_video = 30
method = "dis"
verbose = false
)";
}

TEST_CASE("config: the shipped defaults parse and hold the paper's parameters", "[config]") {
  const Config c = Config::load_default();
  CHECK(c.real("tps.lambda", 0, 1e9) == 10.0);
  CHECK(c.integer("collection_flow.rank", 1, 16) == 4);
  CHECK(c.real("texture.alpha", 0, 10) == 1.0);
  CHECK(c.real("texture.beta", 0, 100) == 20.0);
  CHECK(c.real("texture.tau", 0, 100) == 1.0);
  CHECK(c.real("texture.sigma", 0, 100) == 10.0);
  CHECK(c.integer("canonical.width", 1, 9999) == 194);
  CHECK(c.integer("canonical.height", 1, 9999) == 244);
}

TEST_CASE("config: overrides from text and --set", "[config]") {
  Config c = Config::from_string(kSchema, "schema");
  c.merge_string("[tps]\nlambda = 3\n", "user.toml");  // an integer is fine for a real
  CHECK(c.real("tps.lambda", 0, 100) == 3.0);
  c.set("build.max_frames_per_video=12");
  CHECK(c.integer("build.max_frames_per_video", 1, 100) == 12);
  c.set("build.method=deepflow");  // a bare word for a string key
  CHECK(c.string("build.method") == "deepflow");
  c.set("build.method=\"dis\"");
  CHECK(c.string("build.method") == "dis");
  c.set("build.verbose=true");
  CHECK(c.boolean("build.verbose"));
  CHECK_THAT(c.to_toml(), Contains("max_frames_per_video = 12"));
}

TEST_CASE("config: unknown keys and bad values are refused naming key and line", "[config]") {
  Config c = Config::from_string(kSchema, "schema");
  CHECK_THROWS_WITH(c.merge_string("[tps]\n\nlamda = 3\n", "user.toml"),
                    Contains("user.toml:3") && Contains("unknown key 'tps.lamda'"));
  CHECK_THROWS_WITH(c.merge_string("[tps]\nlambda = \"ten\"\n", "user.toml"),
                    Contains("user.toml:2") && Contains("'tps.lambda' must be a number"));
  CHECK_THROWS_WITH(c.merge_string("[tps\n", "user.toml"), Contains("user.toml:1"));
  CHECK_THROWS_WITH(c.set("tps.lamda=1"), Contains("unknown key 'tps.lamda'"));
  CHECK_THROWS_WITH(c.set("tps.lambda=abc"), Contains("--set tps.lambda=abc"));
  CHECK_THROWS_WITH(c.set("build.max_frames_per_video=1.5"), Contains("must be an integer"));
  CHECK_THROWS_WITH(c.set("nonsense"), Contains("expected key=value"));

  c.merge_string("[tps]\nlambda = -4.0\n", "user.toml");
  CHECK_THROWS_WITH(c.real("tps.lambda", 0, 100), Contains("user.toml:2") &&
                                                      Contains("'tps.lambda'") &&
                                                      Contains("out of range"));
}

TEST_CASE("config: a config file on disk is located in messages", "[config]") {
  const auto path = std::filesystem::temp_directory_path() / "persona_test_config.toml";
  std::ofstream(path) << "[build]\nmax_frames_per_video = 5\nbogus = 1\n";
  Config c = Config::from_string(kSchema, "schema");
  CHECK_THROWS_WITH(c.merge_file(path), Contains(path.string() + ":3") && Contains("build.bogus"));
  CHECK_THROWS_WITH(c.merge_file("/nonexistent/x.toml"), Contains("/nonexistent/x.toml"));
  std::filesystem::remove(path);
}
