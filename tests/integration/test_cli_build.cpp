// persona build and inspect as a user runs them: bad input, errors, Ctrl-C, outputs.
#include <catch2/catch.hpp>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <thread>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/command.hpp"

using namespace persona::test;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

const fs::path kSamples = PERSONA_SAMPLES_DIR;
const fs::path kModels = PERSONA_TEST_MODELS_DIR;

bool has_temp_files(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp-") != std::string::npos) return true;
  return false;
}

}  // namespace

TEST_CASE("cli: every command has --help, and no command is an error", "[cli]") {
  for (const char* cmd : {"--help", "build --help", "inspect --help"}) {
    const auto r = run_command(persona_cmd(cmd));
    INFO(cmd << ": " << r.output);
    CHECK(r.exit_code == 0);
    CHECK_THAT(r.output, Contains("Usage"));
  }
  CHECK(run_command(persona_cmd("")).exit_code != 0);
  const auto r = run_command(persona_cmd("build --help"));
  CHECK_THAT(r.output, Contains("--output") && Contains("--config") && Contains("--set"));
}

TEST_CASE("cli: bad configuration is refused naming the key", "[cli]") {
  const fs::path dir = fresh_dir("config");
  auto r = run_command(persona_cmd("build " + (kSamples / "stills").string() + " -o " +
                                   (dir / "m.persona").string() + " --set tps.lamda=3"));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("unknown key 'tps.lamda'"));
  std::ofstream(dir / "bad.toml") << "[tps]\nlambda = \"ten\"\n";
  r = run_command(persona_cmd("build x -o " + (dir / "m.persona").string() + " --config " +
                              (dir / "bad.toml").string()));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("bad.toml:2") && Contains("tps.lambda"));
  r = run_command(persona_cmd("build x -o m.persona --set tps.lambda=-1"));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("tps.lambda") && Contains("out of range"));
  fs::remove_all(dir);
}

TEST_CASE("cli: an unwritable output fails before any work", "[cli]") {
  const auto r = run_command(
      persona_cmd("build " + (kSamples / "obama").string() + " -o /nonexistent/folder/m.persona"));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("/nonexistent/folder/m.persona") && Contains("cannot write"));
  CHECK_THAT(r.output, !Contains("accepted"));
}

TEST_CASE("cli: a collection without a usable face exits non-zero, skipping bad files", "[cli]") {
  const fs::path dir = fresh_dir("noface");
  cv::Mat3b noise(240, 320);
  cv::randu(noise, 0, 255);
  cv::imwrite((dir / "noise1.png").string(), noise);
  cv::imwrite((dir / "flat.jpg").string(), cv::Mat3b(200, 200, cv::Vec3b(90, 120, 200)));
  std::ofstream(dir / "notes.jpg") << "this is not a JPEG";
  std::ofstream(dir / "readme.txt") << "ignored: not an image extension";
  const fs::path out = dir / "out" / "m.persona";
  fs::create_directories(out.parent_path());
  const auto r = run_command(persona_cmd("build " + dir.string() + " -o " + out.string()));
  INFO(r.output);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("notes.jpg: skipped"));
  CHECK_THAT(r.output, Contains("no usable face in 2 photos"));
  CHECK_FALSE(fs::exists(out));
  CHECK_FALSE(has_temp_files(out.parent_path()));

  const auto missing =
      run_command(persona_cmd("build " + (dir / "absent").string() + " -o " + out.string()));
  CHECK(missing.exit_code == 1);
  CHECK_THAT(missing.output, Contains("absent: no such file or folder"));
  fs::remove_all(dir);
}

TEST_CASE("cli: a single still is too few photos, said plainly", "[cli]") {
  const fs::path dir = fresh_dir("still");
  const auto r =
      run_command(persona_cmd("build " + (kSamples / "stills" / "astronaut.png").string() + " -o " +
                              (dir / "m.persona").string()));
  INFO(r.output);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("only 1 usable face photo,"));
  CHECK_FALSE(fs::exists(dir / "m.persona"));
  fs::remove_all(dir);
}

TEST_CASE("cli: Ctrl-C during a build leaves no partial model", "[cli]") {
  const fs::path dir = fresh_dir("sigint");
  const fs::path out = dir / "m.persona";
  for (int delay_ms : {1500, 6000}) {
    const pid_t pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      const int null = ::open("/dev/null", O_WRONLY);
      ::dup2(null, 1), ::dup2(null, 2);
      ::execl(PERSONA_EXE, PERSONA_EXE, "build", (kSamples / "obama").c_str(), "-o", out.c_str(),
              static_cast<char*>(nullptr));
      ::_exit(127);
    }
    // The delay counts from the handler's installation, not from the start, which a loaded
    // machine can make take longer than the delay itself.
    REQUIRE(wait_until_catches(pid, SIGINT));
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    ::kill(pid, SIGINT);
    int status = 0;
    ::waitpid(pid, &status, 0);
    INFO("interrupted after " << delay_ms << " ms");
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 130);
    CHECK_FALSE(fs::exists(out));
    CHECK_FALSE(has_temp_files(dir));
  }
  fs::remove_all(dir);
}

TEST_CASE("cli: inspect prints, exports and draws a model", "[cli]") {
  const fs::path model = kModels / "aoc.persona";
  auto r = run_command(persona_cmd("inspect --json " + model.string()));
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.output);
  for (const char* key : {"format_version", "grid", "photos", "rejected", "params"})
    CHECK(j.contains(key));
  CHECK(j["grid"] == nlohmann::json::array({194, 244}));
  CHECK(j["photos"].get<int>() >= 20);

  r = run_command(persona_cmd("inspect " + model.string()));
  CHECK(r.exit_code == 0);
  CHECK_THAT(r.output, Contains("photos in the texture bank"));

  const fs::path dir = fresh_dir("inspect");
  r = run_command(persona_cmd("inspect " + model.string() + " --sheet " + (dir / "s.png").string() +
                              " --mesh " + (dir / "m.obj").string()));
  REQUIRE(r.exit_code == 0);
  const cv::Mat sheet = cv::imread((dir / "s.png").string());
  CHECK(sheet.cols >= 6 * 194);
  CHECK(sheet.rows >= 244);
  std::ifstream obj(dir / "m.obj");
  int v = 0, vt = 0, f = 0;
  for (std::string line; std::getline(obj, line);)
    v += line.rfind("v ", 0) == 0, vt += line.rfind("vt ", 0) == 0, f += line.rfind("f ", 0) == 0;
  CHECK(v > 20000);
  CHECK(vt == v);
  CHECK(f > 1.8 * v);
  CHECK(fs::exists(dir / "m.png"));
  CHECK(fs::exists(dir / "m.mtl"));
  r = run_command(persona_cmd("inspect " + model.string() + " --mesh " + (dir / "m.ply").string()));
  CHECK(r.exit_code == 0);
  std::ifstream ply(dir / "m.ply");
  std::string first;
  std::getline(ply, first);
  CHECK(first == "ply");

  r = run_command(persona_cmd("inspect " + (kSamples / "stills" / "astronaut.png").string()));
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.output, Contains("astronaut.png: not a persona model"));
  fs::remove_all(dir);
}
