#include "frame_input.hpp"

#include <cstdlib>
#include <cstring>
#include <memory>
#include <stdexcept>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "cli/puppet_stages.hpp"
#include "config/config.hpp"

namespace persona::fuzz {
namespace {

// Reads the input front to back; past its end every byte is zero.
class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  std::uint8_t u8() { return at_ < size_ ? data_[at_++] : 0; }
  // Low byte first; the reads are sequenced (the operands of | are not).
  std::uint16_t u16() {
    const unsigned lo = u8();
    return static_cast<std::uint16_t>(lo | static_cast<unsigned>(u8()) << 8);
  }
  float f32() {
    const std::uint32_t lo = u16();
    const std::uint32_t bits = lo | static_cast<std::uint32_t>(u16()) << 16;
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_, at_ = 0;
};

void put_u16(std::string& s, int v) {
  s += static_cast<char>(v & 0xff);
  s += static_cast<char>(v >> 8 & 0xff);
}
void put_f32(std::string& s, float f) {
  std::uint32_t bits;
  std::memcpy(&bits, &f, sizeof f);
  put_u16(s, static_cast<int>(bits & 0xffff));
  put_u16(s, static_cast<int>(bits >> 16));
}

constexpr int kMinSide = 16, kMaxWidth = 1024, kMaxHeight = 768, kMaxPicture = 96, kMaxFrames = 4;

// The models and the stages, made once: loading the models and the stages' precomputation
// take seconds, and configure() starts each input's stream afresh.
struct Stages {
  Config cfg = Config::load_default();
  std::unique_ptr<cli::PuppetModels> models;
  std::vector<std::unique_ptr<Stage>> list;

  Stages() {
    const std::filesystem::path dir = fuzz_models_dir();
    models = cli::load_puppet_models(dir / "obama.persona", dir / "aoc.persona", "", cfg);
    list = cli::puppet_stages("composite", *models, cfg);
  }
};

Stages& stages() {
  static Stages s;
  return s;
}

void require_finite(const cv::Mat& m, const char* what) {
  if (!m.empty() && !cv::checkRange(m))
    throw std::logic_error(std::string(what) + " is not finite");
}

}  // namespace

FuzzStream decode_stream(const std::uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  FuzzStream s;
  s.width = kMinSide + in.u16() % (kMaxWidth - kMinSide + 1);
  s.height = kMinSide + in.u16() % (kMaxHeight - kMinSide + 1);
  const int pw = 1 + in.u8() % kMaxPicture, ph = 1 + in.u8() % kMaxPicture;
  s.nearest = in.u8() & 1;
  s.picture.create(ph, pw);
  for (int y = 0; y < ph; ++y)
    for (int x = 0; x < pw; ++x)
      for (int c = 0; c < 3; ++c) s.picture(y, x)[c] = in.u8();
  const int n = 1 + in.u8() % kMaxFrames;
  for (int i = 0; i < n; ++i) {
    FuzzFrame f;
    f.how = in.u8();
    f.shift = in.u8();
    in.u16();
    for (float& v : f.landmarks) v = in.f32();
    for (float& v : f.pose) v = in.f32();
    s.frames.push_back(f);
  }
  return s;
}

std::string encode_stream(const FuzzStream& s) {
  std::string out;
  put_u16(out, s.width - kMinSide);
  put_u16(out, s.height - kMinSide);
  out += static_cast<char>(s.picture.cols - 1);
  out += static_cast<char>(s.picture.rows - 1);
  out += static_cast<char>(s.nearest ? 1 : 0);
  for (int y = 0; y < s.picture.rows; ++y)
    out.append(reinterpret_cast<const char*>(s.picture.ptr(y)),
               3 * static_cast<size_t>(s.picture.cols));
  out += static_cast<char>(s.frames.size() - 1);
  for (const FuzzFrame& f : s.frames) {
    out += static_cast<char>(f.how);
    out += static_cast<char>(f.shift);
    put_u16(out, 0);
    for (float v : f.landmarks) put_f32(out, v);
    for (float v : f.pose) put_f32(out, v);
  }
  return out;
}

std::filesystem::path fuzz_models_dir() {
  if (const char* dir = std::getenv("PERSONA_FUZZ_MODELS")) return dir;
  return PERSONA_FUZZ_MODELS_DIR;
}

void prepare_frame() {
  stages();
}

int frame(const std::uint8_t* data, std::size_t size, int* puppet_frames) {
  const FuzzStream s = decode_stream(data, size);
  Stages& st = stages();
  cv::Mat3b base;
  cv::resize(s.picture, base, {s.width, s.height}, 0, 0,
             s.nearest ? cv::INTER_NEAREST : cv::INTER_LINEAR);
  int out = 0;
  if (puppet_frames) *puppet_frames = 0;
  try {
    FrameFormat format{s.width, s.height, 30};
    for (auto& stage : st.list) format = stage->configure(format);
    for (std::size_t i = 0; i < s.frames.size(); ++i) {
      const FuzzFrame& f = s.frames[i];
      FrameRecord r;
      r.index = r.pts = static_cast<std::int64_t>(i);
      r.arrival = FrameClock::now();
      r.stage_ms.assign(st.list.size() + 2, 0.0);
      cv::Mat3b image(base.size());
      const int shift = f.shift % s.width;
      base.colRange(0, s.width - shift).copyTo(image.colRange(shift, s.width));
      if (shift) base.colRange(s.width - shift, s.width).copyTo(image.colRange(0, shift));
      if (f.how & FuzzFrame::kInvert) cv::bitwise_not(image, image);
      r.image = image;
      for (std::size_t k = 0; k < st.list.size(); ++k) {
        Stage& stage = *st.list[k];
        stage.process(r);
        if (stage.name() == "track" && !(f.how & FuzzFrame::kTrack)) {
          r.landmarks.clear();
          if (!(f.how & FuzzFrame::kNoFace))
            for (int p = 0; p < 68; ++p)
              r.landmarks.emplace_back(f.landmarks[2 * p], f.landmarks[2 * p + 1]);
        }
        if (stage.name() == "pose" && (f.how & FuzzFrame::kSetPose) && !r.landmarks.empty()) {
          Pose pose;
          cv::Rodrigues(cv::Vec3d(f.pose[0], f.pose[1], f.pose[2]), pose.R);
          pose.t = cv::Vec3d(f.pose[3], f.pose[4], f.pose[5]);
          r.pose = pose;
        }
        require_finite(r.driver_delta, "driver_flow's delta");
        require_finite(r.puppet_displacement, "transfer's displacement");
        require_finite(r.texture, "the texture");
      }
      if (r.image.type() != CV_8UC3 || r.image.cols != format.width ||
          r.image.rows != format.height)
        throw std::logic_error("frame " + std::to_string(i) + " came out as " +
                               std::to_string(r.image.cols) + "x" + std::to_string(r.image.rows) +
                               ", not the announced " + std::to_string(format.width) + "x" +
                               std::to_string(format.height));
      ++out;
      if (puppet_frames && !r.texture.empty()) ++*puppet_frames;
    }
  } catch (const std::runtime_error&) {
    // A clear error ends the stream, as it ends a run.
  }
  return out;
}

}  // namespace persona::fuzz
