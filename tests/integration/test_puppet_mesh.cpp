// The dynamic puppet mesh end to end on the samples: the Obama model driven by the AOC clip
// through track -> pose -> driver_flow -> transfer.
#include <catch2/catch.hpp>

#include <filesystem>

#include <opencv2/imgproc.hpp>

#include "eval/metrics.hpp"
#include "face/canonical.hpp"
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
#include "tests/support/maps.hpp"
#include "transfer/rest_expression.hpp"

using namespace persona;

TEST_CASE("puppet mesh: the Obama model's lips follow the AOC driver's",
          "[integration][puppet_mesh]") {
  const std::filesystem::path models = PERSONA_TEST_MODELS_DIR;
  const PersonaModel driver = io::read_model(models / "aoc.persona");
  const PersonaModel puppet = io::read_model(models / "obama.persona");
  const Config cfg = Config::load_default();

  TrackStage track(TrackParams::from_config(cfg));
  PoseStage pose(driver, PoseParams::from_config(cfg));
  DriverFlowStage flow(driver, DriverFlowParams::from_config(cfg),
                       LightFitParams::from_config(cfg));
  TransferStage transfer(driver, puppet, TransferParams::from_config(cfg, puppet.grid),
                         CorrespondenceParams::from_config(cfg),
                         puppet_rest(puppet, driver, RestParams::from_config(cfg)).offset);
  io::VideoReader reader(std::string(PERSONA_SAMPLES_DIR) + "/aoc/aoc.mp4");
  const FrameFormat fmt{reader.info().width, reader.info().height, reader.info().fps};
  for (Stage* s : std::initializer_list<Stage*>{&track, &pose, &flow, &transfer}) s->configure(fmt);

  const cv::Mat3f mean = grid_surface(puppet.mean_depth, puppet.mask, puppet.grid).points;
  // The yardstick for head pose, as persona eval uses it: PnP of each face's points against
  // its own mean shape, the driver's landmarks against the driver model's, the puppet's
  // fiducials as rendered against the puppet model's. One shape for both (the template) reads
  // a difference of proportions as a nod: at the same frontal pose, the template fit reads
  // the Obama model's fiducials at +0.8 deg of pitch and the AOC model's at -1.8 deg, which
  // was the whole 2.6 deg pitch offset this test used to see.
  // Head pose from the points expression does not move (nose, eye corners): the mouth and
  // brows would read an open mouth or raised brows as a nod.
  const std::vector<int> rigid = {27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 39, 42, 45};
  const auto driver3d = lift(driver.mean_fiducials, driver.mean_depth, driver.grid);
  const auto puppet3d = lift(puppet.mean_fiducials, puppet.mean_depth, puppet.grid);
  std::vector<cv::Point3f> driver_rigid, puppet_rigid;
  for (int i : rigid) driver_rigid.push_back(driver3d[i]), puppet_rigid.push_back(puppet3d[i]);
  std::vector<double> yaw_error, roll_error, pitch_offset, rotation_error;
  const Pose to_driver = puppet_to_driver(puppet, driver);
  const cv::Point2f up = puppet.mean_fiducials[62], down = puppet.mean_fiducials[66];
  std::vector<double> driver_open, puppet_open, rof_error, rof_iterations;
  FrameRecord rec;
  for (cv::Mat img; reader.read(img); ++rec.index) {
    rec.image = img;
    for (Stage* s : std::initializer_list<Stage*>{&track, &pose, &flow, &transfer}) s->process(rec);
    INFO("frame " << rec.index << ", " << rec.landmarks.size() << " landmarks");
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
    const Pose driver_pose = solve_pose(driver_rigid, seen, rec.camera);
    const Pose puppet_pose = solve_pose(puppet_rigid, drawn, rec.camera);
    rotation_error.push_back(rotation_difference_deg(driver_pose, puppet_pose));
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
  // The rendered head follows the driver's: each angle, and the whole rotation.
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  INFO("rendered head vs the driver's: median rotation error "
       << median(rotation_error) << " deg; |yaw| " << median(yaw_error) << " deg, |roll| "
       << median(roll_error) << " deg, pitch offset " << median(pitch_offset) << " deg");
  CHECK(median(rotation_error) < 3.0);
  CHECK(median(yaw_error) < 3.0);
  CHECK(median(roll_error) < 3.0);
  CHECK(std::abs(median(pitch_offset)) < 3.0);
  // The puppet starts from the driver's rest (transfer/rest_expression.hpp): over the clip its
  // mesh's lips part as far as the driver's, each in its own face's inter-ocular units (from
  // its mean, the Obama model's mesh read 0.081 against AOC's 0.061; from the rest 0.058).
  const double puppet_iod =
      cv::norm(puppet3d[ibug::kRightEyeOuter] - puppet3d[ibug::kLeftEyeOuter]);
  INFO("median inner-lip opening (inter-ocular): driver " << median(driver_open) << ", puppet mesh "
                                                          << median(puppet_open) / puppet_iod);
  CHECK(std::abs(median(puppet_open) / puppet_iod - median(driver_open)) < 0.01);
}

TEST_CASE("correspondence: the AOC and Obama models match without folds, features on features",
          "[integration][puppet_mesh]") {
  // Two people's smooth averages: where a patch search mismatched them, the correspondence
  // folded (its Jacobian's determinant below zero) and the puppet's mesh with it.
  const std::filesystem::path models = PERSONA_TEST_MODELS_DIR;
  const PersonaModel driver = io::read_model(models / "aoc.persona");
  const PersonaModel puppet = io::read_model(models / "obama.persona");
  const GridCorrespondence c = grid_correspondence(
      driver, puppet, CorrespondenceParams::from_config(Config::load_default()));
  const auto check = [](const cv::Mat2f& map, const cv::Mat1b& from_mask,
                        const std::vector<cv::Point2f>& from, const std::vector<cv::Point2f>& to,
                        const char* name) {
    cv::Mat1b inner;
    cv::erode(from_mask, inner, cv::Mat(), cv::Point(-1, -1), 3);
    int n = 0, folded = 0, squeezed = 0;
    for (int y = 1; y + 1 < map.rows; ++y)
      for (int x = 1; x + 1 < map.cols; ++x) {
        if (!inner(y, x)) continue;
        const double det = test::jacobian_determinant(map, x, y);
        ++n, folded += det <= 0, squeezed += det < 0.25;
      }
    // The fiducials land on the other face's (eyes on eyes, mouth on mouth).
    double err = 0;
    for (int i : kFiducialIndices) {
      const cv::Vec2f at = bilinear(map, from[i]);
      err += cv::norm(cv::Point2f(at[0], at[1]) - to[i]);
    }
    err /= kFiducials;
    INFO(name << ": " << folded << " folded and " << squeezed << " squeezed below 1/4 of " << n
              << " face pixels; fiducials " << err << " px from the other face's");
    CHECK(folded == 0);
    CHECK(squeezed < n / 1000);
    CHECK(err < 1.0);
  };
  check(c.driver_to_puppet, driver.mask, driver.mean_fiducials, puppet.mean_fiducials, "F");
  check(c.puppet_to_driver, puppet.mask, puppet.mean_fiducials, driver.mean_fiducials, "B");
}
