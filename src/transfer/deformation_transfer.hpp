// Deformation transfer with magnitude adjustment (paper §4 and fig. 3): the driver's 3-D
// translation field on its mean mesh becomes a displacement of the puppet's mean mesh, its
// direction the driver's, its magnitude what the same motion means on the puppet's face
// (an eyelid closing travels the puppet's own eye height).
//
// For each puppet vertex x' (driver position x = B(x')): q = M_D(x) + D(x) is located on the
// driver's mesh as its foot point (s, t) plus the offset r = q - M_D(s, t); the puppet's
// counterpart of q is M_P(F(s, t)) + R r, R turning the driver's normal at (s, t) into the
// puppet's at F(s, t); D' = that - M_P(F(x)), f = D^ . D', denoised by ROF (Huber, TV) to f*;
// the mesh is M_P + D^ f*. Both ends of D' go through the same flow F, as the paper's pair
// (M_P(u', v'), M_P(s', t')) with (u', v') = F(u, v): F and B are separate flows,
// F(B(x')) != x', and a base point of M_P(x') would move a still driver's puppet by that
// round trip's error. The paper takes the nearest driver *vertex* to q; the continuous foot
// point makes the transfer exact for sub-pixel motion (driver = puppet gives back D itself).
//
// One departure from the paper: D^ and f are measured along the face (D^ = D_xy / |D_xy|,
// f = D^ . D'_xy), and the puppet's vertex moves by D^ f* along the face onto its own mean
// surface. The driver's D is its 2-D flow lifted onto its mean surface, so its depth is only
// that surface's slope; the paper's 3-D projection onto a direction with the driver's slope
// took up to cos^2 of the angle between the two mean shapes' slopes off every motion (around
// the eyes and mouth, where they differ most, a third of a blink: the upper lids of four
// development drivers moved 0.55-0.69 of their motion onto the Obama model, their eyes' size
// ratios 0.69-1.06), and D^ f* carried the driver's slopes into the puppet's mesh as creases
// beside the nose and along the face's edge.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "config/config.hpp"
#include "face/canonical.hpp"
#include "geometry/bilinear.hpp"
#include "math/rof.hpp"
#include "memory/huge_pages.hpp"

namespace persona {

/// One grid pixel of a surface as Gauss-Newton reads it, packed so one bilinear tap reads
/// it whole: the point and the rows of the tangents' pseudo-inverse (J^T J)^-1 J^T, J = [du dv],
/// which turn a residual into a grid step without a division per step.
struct SurfaceFrame {
  float point[3];
  float step_u[3], step_v[3];
};

/// A mean mesh as images on its grid: vertex positions (cm), unit normals, and the frames
/// Gauss-Newton reads (from the tangents along grid columns and rows, cm per grid pixel).
struct GridSurface {
  cv::Mat3f points;
  cv::Mat3f normals;
  cv::Mat1b mask;
  HugeVector<SurfaceFrame> frames;  ///< row-major, for locate_on_surface (read at random)
};

GridSurface grid_surface(const cv::Mat1f& depth, const cv::Mat1b& mask, const CanonicalGrid& grid);

/// Driver <-> puppet grid correspondence: absolute positions on the other grid.
struct GridCorrespondence {
  cv::Mat2f driver_to_puppet;  ///< F: on the driver grid, the puppet grid position
  cv::Mat2f puppet_to_driver;  ///< B: on the puppet grid, the driver grid position
  /// The identity (driver and puppet on the same grid, same face).
  static GridCorrespondence identity(cv::Size size);
};

struct TransferParams {
  RofParams rof;          ///< denoising of f, in canonical-grid pixel units (as the paper's mesh)
  double px_per_cm = 12;  ///< grid scale: f is denoised in pixels, the mesh is in cm

  /// [transfer] and the grid scale.
  static TransferParams from_config(const Config& cfg, const CanonicalGrid& grid);
};

class DeformationTransfer {
 public:
  /// Fixed per driver/puppet pair; the grids may differ in size.
  DeformationTransfer(GridSurface driver, GridSurface puppet, GridCorrespondence c,
                      TransferParams params);

  /// delta: the driver's translation field D on the driver grid (cm). Returns the puppet's
  /// displacement (D^ f* along the face, onto its mean surface) on the puppet grid (cm);
  /// keeps the ROF state for the next frame.
  const cv::Mat3f& process(const cv::Mat3f& delta);
  /// Forgets the previous frames: the next one starts its foot searches and ROF solve cold.
  void reset();
  /// Where the puppet's displacements start from: an offset along the face on its grid (grid
  /// px, x and y; transfer/rest_expression.hpp). Empty (the default): its mean.
  void set_rest(const cv::Mat2f& offset);

  /// The last frame's raw magnitudes f (before denoising, cm), for tests and inspection.
  const cv::Mat1f& raw_magnitude() const { return raw_; }
  /// The ROF solver's state after the last frame: f* in grid px, the iterations it took.
  const RofState& rof() const { return rof_; }
  const TransferParams& params() const { return params_; }

  /// The per-pixel loop runs eight pixels at a time where the CPU has AVX2 and FMA; off, the
  /// generic loop runs (for tests and benchmarks: both give the same magnitudes).
  void use_simd(bool on) { simd_ = on && simd_available(); }
  static bool simd_available();

 private:
  void magnitudes(const cv::Mat3f& delta, int begin, int end);
  void magnitudes_avx2(const cv::Mat3f& delta, int begin, int end);

  GridSurface driver_, puppet_;
  GridCorrespondence corr_;
  TransferParams params_;
  // Fixed per pair, for each puppet mask pixel x' (row-major index `pixels_[k]`), planar:
  // its driver position x = B(x') (u, v: on the driver grid, clamped to it), the driver's
  // mean mesh there and the puppet's mean mesh at F(x), the base point of D'.
  std::vector<int> pixels_;
  std::vector<float> driver_pos_[2], driver_at_[3], base_[3];
  // On the driver grid, what the loop reads at a foot point, packed: the puppet's point
  // and normal at F (composed once per pair) and the driver's normal.
  struct AtFoot {
    float puppet_point[3], puppet_normal[3], driver_normal[3];
  };
  HugeVector<AtFoot> at_foot_;
  // Per mask pixel k, the last frame's foot point (driver grid), q and the rows of the
  // surface frame GN ended with (step_u, then step_v): where this frame's search starts.
  // Planar, so that the vector path loads and stores eight pixels' worth at once (gathered
  // from an array of structs, they cost a fifth of the loop). Read only where tracked.
  struct FootTracks {
    std::vector<int> tracked;
    std::vector<float> foot[2], q[3], step[6];
  };
  FootTracks tracks_;
  bool simd_ = simd_available();
  RofState rof_;
  cv::Mat1f raw_;
  std::vector<float> direction_[2];  // D^ along the face per mask pixel k, planar
  std::vector<float> rest_[2];       // the rest's offset per mask pixel k (empty: none)
  cv::Mat3f displacement_;
};

/// The unit normal of a grid surface at a grid position.
cv::Vec3f surface_normal(const GridSurface& s, cv::Point2f p);

/// A 3-D point seen from a grid surface: its foot point on the surface (grid position) and
/// what remains from there to the point (mostly along the normal).
struct SurfacePoint {
  cv::Point2f position;
  cv::Vec3f offset;
};

/// Locates q on the surface by Gauss-Newton from `start` (grid position); `tap` (when
/// given) receives the foot point's bilinear tap on the grid.
SurfacePoint locate_on_surface(const GridSurface& s, const cv::Vec3f& q, cv::Point2f start,
                               BilinearTap* tap = nullptr);

}  // namespace persona
