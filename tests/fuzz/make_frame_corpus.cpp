// Writes the seed corpus of the per-frame fuzz target (corpus/frame/) from real tracked
// frames of the samples: each seed is a sample frame shrunk to the stream's picture, with the
// landmarks the track stage found on the full frame and the pose the pose stage solved,
// scaled to the stream's size. Needs the driver model of the main build (fuzz_models_dir()).
//   fuzz_make_frame_corpus SAMPLES_DIR OUT_DIR
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "config/config.hpp"
#include "filters/pose.hpp"
#include "filters/track.hpp"
#include "frame_input.hpp"
#include "io/media/video_reader.hpp"
#include "io/model_file.hpp"

using namespace persona;
namespace fs = std::filesystem;

namespace {

struct Tracked {
  cv::Mat3b image;
  std::vector<cv::Point2f> landmarks;
  Pose pose;
};

// Up to `count` frames `every` apart of a clip (or the one image) with a face, tracked and
// posed as a run does.
std::vector<Tracked> tracked_frames(const fs::path& path, const PersonaModel& driver, int every,
                                    int count) {
  const Config cfg = Config::load_default();
  TrackStage track(TrackParams::from_config(cfg));
  PoseStage pose(driver, PoseParams::from_config(cfg));
  std::vector<Tracked> out;
  std::unique_ptr<io::VideoReader> reader;
  cv::Mat image;
  if (path.extension() == ".png") {
    image = cv::imread(path.string());
  } else {
    reader = std::make_unique<io::VideoReader>(path.string());
    reader->read(image);
  }
  const FrameFormat fmt{image.cols, image.rows, 25};
  track.configure(fmt);
  pose.configure(fmt);
  FrameRecord r;
  for (; !image.empty() && static_cast<int>(out.size()) < count; ++r.index) {
    r.image = image;
    track.process(r);
    pose.process(r);
    if (r.index % every == 0 && !r.landmarks.empty() && r.pose)
      out.push_back({image.clone(), r.landmarks, *r.pose});
    if (!reader || !reader->read(image)) break;
  }
  return out;
}

// A seed of `frames` frames at the sample's size (at most 1024x768, kept in proportion): the
// picture shrunk to `picture` px a side at most.
fuzz::FuzzStream stream_of(const std::vector<Tracked>& frames, int picture, bool nearest,
                           const std::vector<std::uint8_t>& hows) {
  const cv::Size size = frames[0].image.size();
  const double scale = std::min({1.0, 1024.0 / size.width, 768.0 / size.height});
  fuzz::FuzzStream s;
  s.width = static_cast<int>(size.width * scale);
  s.height = static_cast<int>(size.height * scale);
  const double shrink =
      std::min(1.0, picture / static_cast<double>(std::max(size.width, size.height)));
  cv::resize(frames[0].image, s.picture, {}, shrink, shrink, cv::INTER_AREA);
  s.nearest = nearest;
  for (std::size_t i = 0; i < hows.size(); ++i) {
    const Tracked& t = frames[std::min(i, frames.size() - 1)];
    fuzz::FuzzFrame f;
    f.how = hows[i];
    for (int p = 0; p < 68; ++p) {
      f.landmarks[2 * p] = static_cast<float>(t.landmarks[p].x * scale);
      f.landmarks[2 * p + 1] = static_cast<float>(t.landmarks[p].y * scale);
    }
    cv::Vec3d rvec;
    cv::Rodrigues(t.pose.R, rvec);
    for (int k = 0; k < 3; ++k) {
      f.pose[k] = static_cast<float>(rvec[k]);
      f.pose[3 + k] = static_cast<float>(t.pose.t[k]);
    }
    s.frames.push_back(f);
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: fuzz_make_frame_corpus SAMPLES_DIR OUT_DIR\n");
    return 1;
  }
  const fs::path samples = argv[1], out = argv[2];
  fs::create_directories(out);
  const PersonaModel driver = io::read_model(fuzz::fuzz_models_dir() / "aoc.persona");
  using F = fuzz::FuzzFrame;
  int written = 0;
  const auto write = [&](const std::string& name, const fuzz::FuzzStream& s) {
    std::ofstream(out / name, std::ios::binary) << fuzz::encode_stream(s);
    ++written;
  };
  for (const auto& [clip, every] :
       {std::pair{"aoc/aoc.mp4", 40}, std::pair{"obama/clip03.mp4", 50},
        std::pair{"obama/clip12.mp4", 50}, std::pair{"stills/astronaut.png", 1}}) {
    const std::vector<Tracked> frames = tracked_frames(samples / clip, driver, every, 4);
    if (frames.empty()) {
      std::fprintf(stderr, "%s: no tracked face\n", clip);
      return 1;
    }
    const std::string stem = fs::path(clip).stem().string();
    // Tracked by the stages themselves; on a 48 px picture the face is at the edge of what
    // the detector finds (not valid_: most come out without a puppet face).
    write("valid_" + stem + "_tracked", stream_of(frames, 96, false, {F::kTrack, F::kTrack}));
    write(stem + "_tracked_small", stream_of(frames, 48, true, {F::kTrack}));
    // The real landmarks and poses of later frames injected over the first's picture, with a
    // frame that has no face between them.
    write("valid_" + stem + "_injected",
          stream_of(frames, 64, false, {0, F::kSetPose, F::kNoFace, F::kSetPose | F::kInvert}));
  }
  std::printf("fuzz_make_frame_corpus: %d seeds in %s\n", written, out.c_str());
}
