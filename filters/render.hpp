// render: the textured puppet in the output frame (DESIGN §4.7). The puppet's mesh, deformed
// by the transfer, is rasterized with the frame's texture under the driver's pose and
// camera. The mouth interior: with a neutral texture, triangles between the lips that the
// deformation stretches open show the photos' mouth interior that comes with the frame
// (texture/mouth_interior.hpp; the interior colour for models without it), so an opening
// mouth never smears lip texture; an expression texture (warped to the target expression)
// comes with its texture coordinates, and there the stretched triangles show the mouth
// interior of the photos with that expression.
// Output modes: `face` — the puppet on a plain background; `composite` — the puppet's face
// colour-matched to the driver's skin (src/render/colour_match.hpp) and blended in across a
// feathered mask, band by band (src/render/multiband_blend.hpp), its rim only over the
// driver's skin; `side-by-side` — driver | composite. Frames without a face follow the
// no-face policy (filters/no_face.hpp).
#pragma once

#include "face/grid_mesh.hpp"
#include "filters/mesh_render.hpp"
#include "filters/no_face.hpp"
#include "filters/stage.hpp"
#include "model/persona_model.hpp"
#include "render/colour_match.hpp"
#include "render/multiband_blend.hpp"
#include "render/rasterizer.hpp"
#include "render/skin_rim.hpp"
#include "texture/expression_texture.hpp"

namespace persona {

enum class OutputMode { face, composite, side_by_side };

struct RenderParams {
  OutputMode mode = OutputMode::composite;
  NoFaceParams no_face;
  int mesh_step = 3;                    ///< grid pixels between mesh vertices
  double mouth_stretch = 2.5;           ///< area ratio above which a mouth triangle is interior
  cv::Vec3f mouth_colour{35, 30, 55};   ///< BGR of the mouth interior
  cv::Vec3b background{128, 128, 128};  ///< `face` mode
  double feather_px = 6;                ///< width of the composite's soft edge, output pixels
  ColourMatchParams colour;             ///< the composite's colour match
  double skin_rim = 0.15;               ///< face widths of rim drawn over the driver's skin only
  int blend_levels = 3;                 ///< the composite's multi-band blend; 0: alpha blend

  /// [render] and [run] no_face, hold_max_s; `mode` is "face", "composite" or "side-by-side".
  static RenderParams from_config(const Config& cfg, const std::string& mode);
};

class RenderStage : public Stage {
 public:
  RenderStage(const PersonaModel& puppet, const PersonaModel& driver, const RenderParams& params);
  std::string name() const override { return "render"; }
  bool serial() const override { return true; }  // one rasterizer; colour gains and "hold"
  FrameFormat configure(const FrameFormat& input) override;
  void process(FrameRecord& frame) override;

 private:
  /// The puppet drawn into `out` (a copy of the driver frame, or the background).
  void draw(const FrameRecord& frame, cv::Mat3b& out);
  /// texture_ for the frame: its texture and the interior's rows.
  void fill_texture(const FrameRecord& frame);
  /// The mouth's interior triangles get copies textured from the interior's rows (vertices_
  /// is this frame's mesh; the texture is on the mean grid).
  void mark_mouth_interior(const MouthPatch& patch);
  /// Which mouth triangles the deformation stretched open.
  void mark_stretched(std::vector<bool>& interior);

  const PersonaModel& puppet_;
  RenderParams params_;
  GridMesh mesh_;
  cv::Mat3f base_;  // the puppet's mean mesh as grid points (cm)
  Pose to_driver_;
  std::vector<int> mouth_triangles_;    // triangles of the mouth region
  std::vector<cv::Point> mouth_quads_;  // the grid quad of each (column, row in quads)
  std::vector<float> mouth_area_;       // their area on the mean mesh (cm^2)
  cv::Mat1f stretch_, stretch_median_;  // per quad: area / rest area
  std::vector<cv::Point3f> vertices_;
  std::vector<cv::Point2f> uv_;
  std::vector<cv::Vec3i> triangles_;
  cv::Mat4f texture_;  // the frame's texture over the grid (padded BGR), the interior's rows
  cv::Rect interior_;  // where the interior's rows lie on the grid (columns, rows)
  ColourMatch colour_;
  cv::Mat3f matched_;     // this frame's face, colour-matched
  cv::Mat1b coverage16_;  // the feather's scratch: coverage in 16ths, eroded
  cv::Mat1f soft_;        // the feathered alpha before its clamp to the coverage
  SkinRim rim_;
  cv::Mat1f alpha_;  // the composite's mask: feathered, over the driver's skin at the rim
  MultibandBlend blend_;
  Rasterizer raster_;
  HeldFace held_;
  cv::Mat3f held_colour_;  // "hold": the composite's face, as blended
};

}  // namespace persona
