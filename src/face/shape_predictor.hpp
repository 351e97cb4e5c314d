// dlib's 68-landmark shape predictor (Kazemi & Sullivan's cascade of regression trees), read
// from dlib's own model file and evaluated to exactly dlib's landmarks, faster: the leaf
// vectors are packed in one array (dlib allocates each separately and adds it through a BLAS
// call), each cascade level first walks all its trees without branches (they read the same
// pixels, so their leaves are independent), then adds the leaves in dlib's order, prefetching
// a few trees ahead, from huge pages (a fit reads 4 MB of the 65 MB of leaves at random, and
// walks 1.3 MB of split nodes).
// Same features, same additions in the same order: bit-identical results.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <dlib/geometry/vector.h>
#include <dlib/matrix.h>
#include <opencv2/core.hpp>

#include "memory/huge_pages.hpp"

namespace persona {

/// A BGR pixel's gray level as cv::cvtColor(COLOR_BGR2GRAY) makes it, to the bit: its
/// fixed-point weights (ITU-R BT.601 in 15 bits, those of OpenCV's vector path) and rounding.
/// tests/integration/test_shape_predictor.cpp compares the two over all 2^24 colours.
inline uchar gray_of_bgr(const uchar* p) {
  return static_cast<uchar>((p[0] * 3735 + p[1] * 19235 + p[2] * 9798 + (1 << 14)) >> 15);
}

class ShapePredictor {
 public:
  /// Reads a dlib shape_predictor file (e.g. shape_predictor_68_face_landmarks.dat). Throws
  /// std::runtime_error naming the file if it is missing, not a dlib shape predictor, or does
  /// not predict 68 landmarks.
  explicit ShapePredictor(const std::string& path);

  /// The 68 landmarks fitted inside a face box (it may reach outside the photo; pixels there
  /// read as 0, as in dlib), photo pixels rounded as dlib rounds them. Thread-safe. The photo
  /// is 8-bit gray, or BGR read as cv::cvtColor's gray to the bit (at the few thousand pixels
  /// the cascade reads, so a tracked frame needs no conversion); else std::invalid_argument.
  std::vector<cv::Point2f> fit(const cv::Mat& image, const cv::Rect& box) const;

 private:
  struct Split {
    std::uint32_t idx1, idx2;  ///< feature pixels compared, of the tree's cascade level
    float thresh;              ///< left child when pixel idx1 - pixel idx2 > thresh
  };

  dlib::matrix<float, 0, 1> initial_shape_;  ///< mean shape, box-normalised, (x, y) pairs
  /// Per cascade level, each feature pixel as an offset from its nearest initial-shape point.
  std::vector<std::vector<unsigned long>> anchor_idx_;
  std::vector<std::vector<dlib::vector<float, 2>>> deltas_;
  std::size_t trees_ = 0;     ///< trees per cascade level
  std::size_t splits_ = 0;    ///< split nodes per tree (a complete tree: leaves = splits + 1)
  HugeVector<Split> nodes_;   ///< [level][tree][node], breadth first as dlib stores them
  HugeVector<float> leaves_;  ///< [level][tree][leaf][shape coordinate] (read at random)
};

}  // namespace persona
