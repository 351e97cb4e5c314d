#include "io/collection.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <set>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "io/media/video_reader.hpp"

namespace persona::io {
namespace {

std::string lower_extension(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e;
}

bool is_video_file(const std::filesystem::path& p) {
  static const std::set<std::string> kVideo = {".mp4", ".mkv", ".mov",  ".webm", ".avi",
                                               ".m4v", ".mpg", ".mpeg", ".ts",   ".flv"};
  return kVideo.count(lower_extension(p)) > 0;
}

cv::Mat1b thumbnail(const cv::Mat& bgr) {
  cv::Mat1b g, t;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  cv::resize(g, t, cv::Size(64, 64), 0, 0, cv::INTER_AREA);
  return t;
}

}  // namespace

bool is_image_file(const std::filesystem::path& p) {
  static const std::set<std::string> kImage = {".jpg", ".jpeg", ".png", ".webp",
                                               ".bmp", ".tif",  ".tiff"};
  return kImage.count(lower_extension(p)) > 0;
}

CollectionParams CollectionParams::from_config(const Config& cfg) {
  CollectionParams p;
  p.max_frames_per_video = static_cast<int>(cfg.integer("build.max_frames_per_video", 1, 100000));
  p.duplicate_threshold = cfg.real("build.duplicate_threshold", 0.0, 255.0);
  return p;
}

struct PhotoCollection::Impl {
  CollectionParams params;
  std::vector<std::filesystem::path> files;
  size_t next_file = 0;
  int unreadable = 0, duplicates = 0;

  // The video being sampled.
  std::unique_ptr<VideoReader> video;
  std::string video_name;
  std::vector<std::int64_t> wanted;  // frame indices to keep, ascending
  size_t next_wanted = 0;
  std::int64_t frame_index = 0;
  cv::Mat1b last_kept;

  void skip(const std::filesystem::path& f, const std::string& why) {
    ++unreadable;
    std::fprintf(stderr, "persona: warning: %s: skipped (%s)\n", f.string().c_str(), why.c_str());
  }

  bool open_video(const std::filesystem::path& f) {
    try {
      video = std::make_unique<VideoReader>(f.string());
    } catch (const std::exception& e) {
      skip(f, std::string("not an image or video: ") + e.what());
      return false;
    }
    video_name = f.string();
    const std::int64_t n = std::max<std::int64_t>(1, video->info().frame_count);
    const std::int64_t k = std::min<std::int64_t>(params.max_frames_per_video, n);
    wanted.clear();
    for (std::int64_t j = 0; j < k; ++j)
      wanted.push_back(static_cast<std::int64_t>((j + 0.5) * static_cast<double>(n) / k));
    next_wanted = 0;
    frame_index = 0;
    last_kept.release();
    return true;
  }

  std::optional<CollectionPhoto> next_frame() {
    cv::Mat frame;
    while (next_wanted < wanted.size()) {
      bool ok = false;
      try {
        ok = video->read(frame);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "persona: warning: %s\n", e.what());
      }
      if (!ok) break;
      const std::int64_t i = frame_index++;
      if (i < wanted[next_wanted]) continue;
      ++next_wanted;
      const cv::Mat1b thumb = thumbnail(frame);
      if (!last_kept.empty() &&
          cv::norm(thumb, last_kept, cv::NORM_L1) / thumb.total() < params.duplicate_threshold) {
        ++duplicates;
        continue;
      }
      last_kept = thumb;
      return CollectionPhoto{video_name + "#" + std::to_string(i), frame};
    }
    video.reset();
    return std::nullopt;
  }
};

PhotoCollection::PhotoCollection(const std::vector<std::filesystem::path>& inputs,
                                 const CollectionParams& params)
    : impl_(std::make_unique<Impl>()) {
  impl_->params = params;
  for (const auto& in : inputs) {
    std::error_code ec;
    if (std::filesystem::is_directory(in, ec)) {
      std::vector<std::filesystem::path> found;
      for (const auto& e : std::filesystem::recursive_directory_iterator(
               in, std::filesystem::directory_options::skip_permission_denied))
        if (e.is_regular_file() && (is_image_file(e.path()) || is_video_file(e.path())))
          found.push_back(e.path());
      std::sort(found.begin(), found.end());
      impl_->files.insert(impl_->files.end(), found.begin(), found.end());
    } else if (std::filesystem::exists(in, ec)) {
      impl_->files.push_back(in);
    } else {
      throw std::runtime_error(in.string() + ": no such file or folder");
    }
  }
}

PhotoCollection::~PhotoCollection() = default;

int PhotoCollection::expected() const {
  int n = 0;
  for (const auto& f : impl_->files) n += is_image_file(f) ? 1 : impl_->params.max_frames_per_video;
  return n;
}

std::optional<CollectionPhoto> PhotoCollection::next() {
  auto& I = *impl_;
  for (;;) {
    if (I.video)
      if (auto p = I.next_frame()) return p;
    if (I.next_file >= I.files.size()) return std::nullopt;
    const auto& f = I.files[I.next_file++];
    if (is_image_file(f)) {
      // IMREAD_COLOR honours the EXIF orientation.
      cv::Mat img = cv::imread(f.string(), cv::IMREAD_COLOR);
      if (img.empty()) {
        I.skip(f, "not a readable image");
        continue;
      }
      return CollectionPhoto{f.string(), img};
    }
    I.open_video(f);
  }
}

int PhotoCollection::unreadable() const {
  return impl_->unreadable;
}
int PhotoCollection::duplicates() const {
  return impl_->duplicates;
}

}  // namespace persona::io
