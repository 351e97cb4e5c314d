// The dynamic puppet mesh end to end on the samples: the Obama model driven by the AOC clip
// through track -> pose -> driver_flow -> transfer.
#include <catch2/catch.hpp>

#include <filesystem>

#include "eval/metrics.hpp"
#include "face/canonical.hpp"
#include "face/face_template.hpp"
#include "face/landmarks.hpp"
#include "filters/driver_flow.hpp"
#include "filters/mesh_render.hpp"
#include "filters/pose.hpp"
#include "filters/track.hpp"
#include "filters/transfer.hpp"
#include "geometry/bilinear.hpp"
#include "geometry/rigid_align.hpp"
#include "io/media/video_reader.hpp"
#include "io/model_file.hpp"

using namespace persona;

TEST_CASE("puppet mesh: the Obama model's lips follow the AOC driver's",
          "[integration][puppet_mesh]") {
  const std::filesystem::path models = PERSONA_TEST_MODELS_DIR;
  const PersonaModel driver = io::read_model(models / "aoc.persona");
  const PersonaModel puppet = io::read_model(models / "obama.persona");
  const Config cfg = Config::load_default();

  TrackStage track(TrackParams::from_config(cfg));
  PoseStage pose(driver, PoseParams::from_config(cfg));
  DriverFlowStage flow(driver, DriverFlowParams::from_config(cfg));
  TransferStage transfer(driver, puppet, TransferParams::from_config(cfg, puppet.grid), {});
  io::VideoReader reader(std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4");
  const FrameFormat fmt{reader.info().width, reader.info().height, reader.info().fps};
  for (Stage* s : std::initializer_list<Stage*>{&track, &pose, &flow, &transfer}) s->configure(fmt);

  const cv::Mat3f mean = grid_surface(puppet.mean_depth, puppet.mask, puppet.grid).points;
  // The yardstick for head pose, as persona eval uses it: PnP of 49 fiducials against the
  // template, for the driver's landmarks and for the puppet's fiducials as rendered.
  const FaceTemplate tmpl = load_face_template(data_dir() / "template");
  const auto tmpl3d = lift(template_landmarks(tmpl, puppet.grid),
                           template_shape(tmpl, puppet.grid).depth, puppet.grid);
  // Head pose from the points expression does not move (nose, eye corners): the mouth and
  // brows would read an open mouth or raised brows as a nod.
  const std::vector<int> rigid = {27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 39, 42, 45};
  std::vector<cv::Point3f> tmpl49;
  for (int i : rigid) tmpl49.push_back(tmpl3d[i]);
  std::vector<double> yaw_error, roll_error, pitch_offset;
  const Pose to_driver = puppet_to_driver(puppet, driver);
  const cv::Point2f up = puppet.mean_fiducials[62], down = puppet.mean_fiducials[66];
  std::vector<double> driver_open, puppet_open, rof_error, rof_iterations;
  FrameRecord rec;
  for (cv::Mat img; reader.read(img); ++rec.index) {
    rec.image = img;
    for (Stage* s : std::initializer_list<Stage*>{&track, &pose, &flow, &transfer}) s->process(rec);
    REQUIRE(!rec.puppet_displacement.empty());
    if (rec.index % 10 == 0) {
      // The warm-started ROF of this frame against a fully converged solve of the same f.
      const DeformationTransfer& t = transfer.transfer();
      RofParams converged = t.params().rof;
      converged.iterations = 3000;
      converged.tolerance = 0;
      RofState fresh;
      const cv::Mat1f g = t.raw_magnitude() * t.params().px_per_cm;
      const cv::Mat1f& ref = rof_huber(g, puppet.mask, converged, fresh);
      rof_error.push_back(cv::norm(t.rof().f, ref, cv::NORM_L2, puppet.mask) /
                          cv::norm(ref, cv::NORM_L2, puppet.mask));
      rof_iterations.push_back(t.rof().iterations);
    }
    const auto& l = rec.landmarks;
    const double iod = cv::norm(l[ibug::kRightEyeOuter] - l[ibug::kLeftEyeOuter]);
    driver_open.push_back(cv::norm(l[62] - l[66]) / iod);
    const cv::Vec3f a = bilinear(mean, up) + bilinear(rec.puppet_displacement, up);
    const cv::Vec3f b = bilinear(mean, down) + bilinear(rec.puppet_displacement, down);
    puppet_open.push_back(a[1] - b[1]);  // +y is up: the upper lip above the lower

    const Pose render_pose = compose(to_driver, *rec.pose);  // as the mesh stage draws it
    std::vector<cv::Point2f> drawn, seen;
    for (int i : rigid) {
      const cv::Point2f g = puppet.mean_fiducials[i];
      const cv::Vec3f v = bilinear(mean, g) + bilinear(rec.puppet_displacement, g);
      drawn.push_back(cv::Point2f(render_pose.project({v[0], v[1], v[2]}, rec.camera)));
      seen.push_back(l[i]);
    }
    const Pose driver_pose = solve_pose(tmpl49, seen, rec.camera);
    const Pose puppet_pose = solve_pose(tmpl49, drawn, rec.camera);
    const HeadAngles hd = head_angles(driver_pose), hp = head_angles(puppet_pose);
    yaw_error.push_back(std::abs(hd.yaw - hp.yaw));
    roll_error.push_back(std::abs(hd.roll - hp.roll));
    pitch_offset.push_back(hp.pitch - hd.pitch);
  }
  REQUIRE(driver_open.size() == 200);
  // Issue 4: the per-frame ROF within 1 % (relative L2) of a fully converged solve.
  const double worst_rof = *std::max_element(rof_error.begin(), rof_error.end());
  INFO("ROF vs converged: worst relative L2 " << worst_rof << " over " << rof_error.size()
                                              << " frames; mean iterations "
                                              << cv::mean(rof_iterations)[0]);
  CHECK(worst_rof < 0.01);
  const double r = eval::correlate(driver_open, puppet_open, 0).r;
  const auto [lo, hi] = std::minmax_element(puppet_open.begin(), puppet_open.end());
  INFO("inner-lip opening: driver vs puppet mesh Pearson " << r << "; puppet opening " << *lo
                                                           << " to " << *hi << " cm");
  CHECK(r > 0.8);
  // The rendered head turns (yaw) and tilts (roll) with the driver's. Pitch is not asserted:
  // this yardstick reads the two faces' different vertical proportions (nose length, eye to
  // nose) as a nod, a constant offset of ~1-3 deg between two people (reported).
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  INFO("rendered head vs the driver's: median |yaw| error "
       << median(yaw_error) << " deg, |roll| " << median(roll_error) << " deg; median pitch offset "
       << median(pitch_offset) << " deg");
  CHECK(median(yaw_error) < 3.0);
  CHECK(median(roll_error) < 3.0);
}
