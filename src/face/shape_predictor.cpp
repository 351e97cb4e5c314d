#include "face/shape_predictor.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <dlib/image_processing/shape_predictor.h>
#include <dlib/serialize.h>

#include "face/landmarks.hpp"

namespace persona {

namespace {

// Trees whose leaves are prefetched ahead of the one being added. Most of the gain over dlib
// is the packed leaves and the branch-free walks; prefetching added 0-5 % on aoc.mp4, with
// any distance from 1 to 16 trees.
constexpr std::size_t kPrefetchTrees = 4;

unsigned long read_count(std::istream& in) {
  unsigned long n = 0;
  dlib::deserialize(n, in);
  return n;
}

}  // namespace

// The file is dlib's serialization of a shape_predictor: version 1, the initial shape, the
// forests (std::vector per level of std::vector of trees, each its splits then its leaf
// matrices), the anchor indices and the deltas, read here with dlib's own functions in that
// order, the leaves straight into one array.
ShapePredictor::ShapePredictor(const std::string& path) {
  if (!std::filesystem::is_regular_file(path))
    throw std::runtime_error(path + ": landmark model not found (install Debian's libdlib-data)");
  std::string part = "the version";
  try {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("cannot be opened");
    int version = 0;
    dlib::deserialize(version, in);
    if (version != 1) throw std::runtime_error("version " + std::to_string(version) + ", not 1");
    part = "the initial shape";
    dlib::deserialize(initial_shape_, in);
    const std::size_t dim = initial_shape_.size();
    if (dim == 0 || dim % 2 != 0)
      throw std::runtime_error(std::to_string(dim) + " coordinates, not (x, y) pairs");
    part = "the forests";
    const std::size_t levels = read_count(in);
    const auto file_size = std::filesystem::file_size(path);
    for (std::size_t l = 0; l < levels; ++l) {
      part = "cascade level " + std::to_string(l);
      const std::size_t trees = read_count(in);
      if (l == 0) trees_ = trees;
      if (trees == 0 || trees != trees_)
        throw std::runtime_error(std::to_string(trees) + " trees, not " + std::to_string(trees_));
      for (std::size_t t = 0; t < trees_; ++t) {
        part = "tree " + std::to_string(t) + " of cascade level " + std::to_string(l);
        const std::size_t splits = read_count(in);
        if (l == 0 && t == 0) {
          splits_ = splits;
          // Every serialized number takes at least a byte: a size beyond the file's is corrupt,
          // and the checked size is safe to reserve.
          if (static_cast<double>(levels) * trees_ * (splits_ + 1.0) * dim > file_size)
            throw std::runtime_error("more leaf values than the file has bytes");
          nodes_.reserve(levels * trees_ * splits_);
          leaves_.reserve(levels * trees_ * (splits_ + 1) * dim);
        }
        if (splits != splits_ || (splits_ & (splits_ + 1)) != 0)
          throw std::runtime_error(std::to_string(splits) +
                                   " splits (all trees must be complete and of one depth)");
        for (std::size_t s = 0; s < splits_; ++s) {
          dlib::impl::split_feature f;
          using dlib::deserialize;
          deserialize(f, in);  // split_feature's own, found by argument-dependent lookup
          nodes_.push_back({static_cast<std::uint32_t>(std::min<unsigned long>(f.idx1, UINT32_MAX)),
                            static_cast<std::uint32_t>(std::min<unsigned long>(f.idx2, UINT32_MAX)),
                            f.thresh});
        }
        if (read_count(in) != splits_ + 1)
          throw std::runtime_error("not one leaf more than splits");
        for (std::size_t k = 0; k <= splits_; ++k) {
          // A matrix: -rows, -cols (older files: rows, cols), then its values.
          long rows = 0, cols = 0;
          dlib::deserialize(rows, in);
          dlib::deserialize(cols, in);
          if (static_cast<std::size_t>(std::abs(rows)) != dim || std::abs(cols) != 1)
            throw std::runtime_error("a leaf of " + std::to_string(std::abs(rows)) + "x" +
                                     std::to_string(std::abs(cols)) + " values, not " +
                                     std::to_string(dim) + "x1");
          for (std::size_t i = 0; i < dim; ++i) {
            float v = 0;
            dlib::deserialize(v, in);
            leaves_.push_back(v);
          }
        }
      }
    }
    part = "the feature pixels";
    dlib::deserialize(anchor_idx_, in);
    dlib::deserialize(deltas_, in);
    if (anchor_idx_.size() != levels || deltas_.size() != levels)
      throw std::runtime_error("not one set per cascade level");
    for (std::size_t l = 0; l < levels; ++l) {
      const std::size_t pixels = deltas_[l].size();
      if (anchor_idx_[l].size() != pixels)
        throw std::runtime_error("unequal anchors and offsets at level " + std::to_string(l));
      for (unsigned long a : anchor_idx_[l])
        if (a >= dim / 2) throw std::runtime_error("an anchor beyond the shape");
      for (std::size_t n = 0; n < trees_ * splits_; ++n) {
        const Split& s = nodes_[l * trees_ * splits_ + n];
        if (s.idx1 >= pixels || s.idx2 >= pixels)
          throw std::runtime_error("a split on a pixel level " + std::to_string(l) +
                                   " does not have");
      }
    }
  } catch (const std::exception& e) {
    // dlib's messages run on over several lines; the first says what failed.
    const std::string what = e.what();
    throw std::runtime_error(path + ": not a dlib shape predictor (" + part + ": " +
                             what.substr(0, what.find('\n')) + ")");
  }
  if (initial_shape_.size() != 2 * kLandmarks)
    throw std::runtime_error(path + ": predicts " + std::to_string(initial_shape_.size() / 2) +
                             " landmarks, not 68");
}

std::vector<cv::Point2f> ShapePredictor::fit(const cv::Mat& image, const cv::Rect& box) const {
  if (image.type() != CV_8UC1 && image.type() != CV_8UC3)
    throw std::invalid_argument("shape predictor: the photo must be 8-bit gray or BGR");
  const bool bgr = image.channels() == 3;
  const dlib::rectangle rect(box.x, box.y, box.x + box.width - 1, box.y + box.height - 1);
  const dlib::rectangle area(0, 0, image.cols - 1, image.rows - 1);
  const dlib::point_transform_affine to_image = dlib::impl::unnormalizing_tform(rect);
  const std::size_t dim = initial_shape_.size();
  const std::size_t tree_values = (splits_ + 1) * dim;
  const std::size_t levels = anchor_idx_.size();
  dlib::matrix<float, 0, 1> shape = initial_shape_;
  float* cur = &shape(0);
  std::vector<float> pixels;
  std::vector<const float*> leaf(trees_);
  for (std::size_t l = 0; l < levels; ++l) {
    // The feature pixels, as dlib's extract_feature_pixel_values() places them (0 off the
    // photo); a BGR photo is read as its gray, only where the cascade looks.
    const dlib::matrix<float, 2, 2> tform = dlib::matrix_cast<float>(
        dlib::impl::find_tform_between_shapes(initial_shape_, shape).get_m());
    pixels.resize(deltas_[l].size());
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      const dlib::point p =
          to_image(tform * deltas_[l][i] + dlib::impl::location(shape, anchor_idx_[l][i]));
      if (!area.contains(p))
        pixels[i] = 0;
      else if (bgr)
        pixels[i] = gray_of_bgr(image.ptr<uchar>(p.y()) + 3 * p.x());
      else
        pixels[i] = image.ptr<uchar>(p.y())[p.x()];
    }
    // Walk every tree first, without branches: the comparisons are unpredictable and the
    // trees independent, so their walks overlap.
    const Split* nodes = &nodes_[l * trees_ * splits_];
    const float* leaves = &leaves_[l * trees_ * tree_values];
    for (std::size_t t = 0; t < trees_; ++t, nodes += splits_) {
      std::size_t i = 0;
      while (i < splits_)
        i = 2 * i + 2 - (pixels[nodes[i].idx1] - pixels[nodes[i].idx2] > nodes[i].thresh);
      leaf[t] = leaves + t * tree_values + (i - splits_) * dim;
    }
    const auto prefetch = [dim](const float* v) {
      const char* c = reinterpret_cast<const char*>(v);
      for (std::size_t b = 0; b < dim * sizeof(float); b += 64) __builtin_prefetch(c + b);
      __builtin_prefetch(c + dim * sizeof(float) - 1);
    };
    for (std::size_t t = 0; t < std::min(kPrefetchTrees, trees_); ++t) prefetch(leaf[t]);
    // dlib's sums: each coordinate gets the trees' leaves added in tree order.
    for (std::size_t t = 0; t < trees_; ++t) {
      if (t + kPrefetchTrees < trees_) prefetch(leaf[t + kPrefetchTrees]);
      const float* v = leaf[t];
      for (std::size_t k = 0; k < dim; ++k) cur[k] += v[k];
    }
  }
  std::vector<cv::Point2f> pts(dim / 2);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const dlib::point p = to_image(dlib::impl::location(shape, i));
    pts[i] = {static_cast<float>(p.x()), static_cast<float>(p.y())};
  }
  return pts;
}

}  // namespace persona
