// The calibrate stage on the live path (a camera's: frames keep flowing while the model is
// built), fed the AOC clip's frames in process: an empty room first, then the driver.
#include <catch2/catch.hpp>

#include <chrono>
#include <filesystem>
#include <memory>
#include <thread>

#include "filters/calibrate.hpp"
#include "filters/driver_flow.hpp"
#include "filters/mesh_render.hpp"
#include "filters/pose.hpp"
#include "filters/track.hpp"
#include "filters/transfer.hpp"
#include "io/media/video_reader.hpp"
#include "io/model_cache.hpp"
#include "io/model_file.hpp"

using namespace persona;

TEST_CASE("calibrate: a camera's frames flow through calibration, then drive the puppet",
          "[integration][calibrate]") {
  const std::filesystem::path models = PERSONA_TEST_MODELS_DIR;
  const PersonaModel puppet = io::read_model(models / "obama.persona");
  const Config cfg = Config::load_default();
  const std::string clip = std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4";

  struct Models {
    PersonaModel driver;
  };
  int builds = 0;
  CalibrateStage::BuildFn build = [&](const std::vector<cv::Mat>& frames,
                                      const std::atomic<bool>& cancel) {
    ++builds;
    std::vector<io::CollectionPhoto> photos;
    for (size_t i = 0; i < frames.size(); ++i)
      photos.push_back({"live#" + std::to_string(i), frames[i]});
    auto m = std::make_shared<Models>();
    m->driver = io::build_driver_model(photos, cfg, "the camera", &cancel);
    CalibrateStage::Built b;
    b.stages.push_back(std::make_unique<TrackStage>(TrackParams::from_config(cfg)));
    b.stages.push_back(std::make_unique<PoseStage>(m->driver, PoseParams::from_config(cfg)));
    b.stages.push_back(std::make_unique<DriverFlowStage>(
        m->driver, DriverFlowParams::from_config(cfg), LightFitParams::from_config(cfg)));
    b.stages.push_back(std::make_unique<TransferStage>(
        m->driver, puppet, TransferParams::from_config(cfg, puppet.grid),
        CorrespondenceParams::from_config(cfg), cv::Mat2f()));
    b.stages.push_back(
        std::make_unique<MeshRenderStage>(puppet, m->driver, NoFaceParams::from_config(cfg)));
    b.models = std::move(m);
    return b;
  };
  CalibrateParams params = CalibrateParams::from_config(cfg);
  params.seconds = 2;
  params.wait = false;
  CalibrateStage stage(params, build, [](FrameFormat f) { return f; });
  auto reader = std::make_unique<io::VideoReader>(clip);
  const FrameFormat in{reader->info().width, reader->info().height, reader->info().fps};
  const FrameFormat out = stage.configure(in);
  CHECK(out.width == in.width);
  CHECK(out.height == in.height);
  const int window = static_cast<int>(params.seconds * in.fps);  // 50 frames

  // The clip over and over, as a camera would go on sending; the first window sees nobody.
  cv::Mat image;
  auto next = [&] {
    if (!reader->read(image)) {
      reader = std::make_unique<io::VideoReader>(clip);
      REQUIRE(reader->read(image));
    }
    return image;
  };
  FrameRecord r;
  int overlaid = 0, while_building = 0, puppet_frames = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  for (r.index = 0; puppet_frames < 20 && std::chrono::steady_clock::now() < deadline; ++r.index) {
    const cv::Mat frame =
        r.index < window ? cv::Mat(cv::Mat::zeros(next().size(), CV_8UC3)) : next().clone();
    r.image = frame;
    const bool before = stage.calibrated();
    stage.process(r);
    REQUIRE(r.image.size() == frame.size());
    if (!stage.calibrated()) {
      // The driver's frame as it is, with the text in a darkened band at the top.
      cv::Mat d;
      cv::absdiff(r.image, frame, d);
      const cv::Rect below(0, 60, frame.cols, frame.rows - 60);
      CHECK(cv::norm(d(below), cv::NORM_INF) == 0);
      if (r.index >= window) {
        CHECK(cv::mean(d(cv::Rect(0, 0, frame.cols, 10)))[0] > 20);
        ++overlaid;
      }
      if (r.index >= 2 * window) ++while_building;
      // Not faster than a camera would send them, and the build gets the CPU meanwhile.
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    } else {
      // The puppet stages took over.
      if (before) {
        REQUIRE(r.pose.has_value());
        CHECK(!r.puppet_displacement.empty());
      }
      ++puppet_frames;
    }
  }
  INFO("builds " << builds << ", frames overlaid " << overlaid << ", of them while building "
                 << while_building << ", puppet frames " << puppet_frames);
  CHECK(builds == 2);         // the empty room failed; the driver's window built the model
  CHECK(while_building > 0);  // frames kept flowing during the build
  CHECK(puppet_frames == 20);
}
