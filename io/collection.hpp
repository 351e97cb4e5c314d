// A person's photo collection as `persona build` takes it: image files, folders (searched
// recursively) and videos (frames sampled evenly over the whole video).
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "config/config.hpp"

namespace persona::io {

struct CollectionParams {
  int max_frames_per_video = 30;     ///< frames sampled evenly over a video, at most
  double duplicate_threshold = 2.0;  ///< thumbnail mean abs difference below which a frame repeats

  static CollectionParams from_config(const Config& cfg);
};

struct CollectionPhoto {
  std::string name;  ///< file name; "FILE#N" for frame N of a video
  cv::Mat bgr;
};

class PhotoCollection {
 public:
  /// Expands the inputs. Throws std::runtime_error naming an input that does not exist.
  PhotoCollection(const std::vector<std::filesystem::path>& inputs, const CollectionParams& params);
  ~PhotoCollection();

  /// Photos to expect (images plus frames to sample), for progress.
  int expected() const;
  /// The next photo, nullopt when done. A file that cannot be read is skipped with a
  /// warning on stderr and counted.
  std::optional<CollectionPhoto> next();

  int unreadable() const;  ///< files skipped
  int duplicates() const;  ///< video frames skipped as near-duplicates

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// True for the image extensions a folder is searched for (jpg, jpeg, png, webp, bmp, tif, tiff).
bool is_image_file(const std::filesystem::path& p);

}  // namespace persona::io
