#include "build/build_model.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <stdexcept>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <opencv2/imgproc.hpp>

#include "build/collection_flow.hpp"
#include "face/face_detector.hpp"
#include "face/face_template.hpp"
#include "face/frontalize.hpp"
#include "face/landmarks.hpp"
#include "geometry/warp.hpp"
#include "math/low_rank.hpp"
#include "math/normal_integration.hpp"
#include "math/photometric_stereo.hpp"
#include "math/tps.hpp"
#include "texture/pyramid.hpp"

namespace persona {
namespace {

struct Params {
  DetectorParams detect;
  int min_face_px;
  double max_fit_error;
  double max_angle_deg;
  FrontalizeParams frontalize;
  double tps_lambda;
  CollectionFlowParams flow;
  int rounds;
  double prior_weight, prior_weight_ill_posed, min_conditioning, full_conditioning;
  PhotometricStereoParams ps;
  int levels;
  ExpressionWeightParams weights;

  explicit Params(const Config& c)
      : detect(DetectorParams::from_config(c)),
        min_face_px(static_cast<int>(c.integer("detect.min_face_px", 8, 4096))),
        max_fit_error(c.real("detect.max_fit_error", 0.0, 10.0)),
        max_angle_deg(c.real("detect.max_angle_deg", 0.0, 90.0)),
        frontalize(FrontalizeParams::from_config(c)),
        tps_lambda(c.real("tps.lambda", 0.0, 1e9)),
        flow(CollectionFlowParams::from_config(c)),
        rounds(static_cast<int>(c.integer("photometric_stereo.rounds", 1, 5))),
        prior_weight(c.real("photometric_stereo.prior_weight", 0.0, 1e6)),
        prior_weight_ill_posed(c.real("photometric_stereo.prior_weight_ill_posed", 0.0, 1e6)),
        min_conditioning(c.real("photometric_stereo.min_conditioning", 0.0, 1.0)),
        full_conditioning(c.real("photometric_stereo.full_conditioning", 0.0, 1.0)),
        levels(static_cast<int>(c.integer("texture.levels", 1, 8))) {
    if (min_conditioning > full_conditioning)
      throw std::runtime_error(
          "config: photometric_stereo.min_conditioning must not exceed full_conditioning");
    ps.min_intensity = c.real("photometric_stereo.min_intensity", 0.0, 255.0);
    ps.max_intensity = c.real("photometric_stereo.max_intensity", 0.0, 255.0);
    if (ps.min_intensity >= ps.max_intensity)
      throw std::runtime_error(
          "config: photometric_stereo.min_intensity must be below "
          "photometric_stereo.max_intensity");
    weights.alpha = c.real("texture.alpha", 0.0, 10.0);
    weights.beta = c.real("texture.beta", 0.0, 100.0);
    weights.tau = c.real("texture.tau", 0.0, 100.0);
    weights.sigma = c.real("texture.sigma", 0.1, 1000.0);
  }
};

/// A photo accepted by add_photo: a crop around the face, enough to warp it again.
struct Candidate {
  int index;
  std::string name;
  cv::Mat3b crop;
  cv::Point offset;  // of the crop in the photo
  cv::Size photo_size;
  std::vector<cv::Point2f> landmarks;  // photo pixels
};

/// Visibility-weighted mean of BGR images on the grid (pixels no photo saw are black).
cv::Mat3b weighted_average(const std::vector<cv::Mat3f>& images,
                           const std::vector<cv::Mat1b>& valid) {
  const cv::Size size = images.front().size();
  cv::Mat3f sum = cv::Mat3f::zeros(size);
  cv::Mat1f count = cv::Mat1f::zeros(size);
  for (size_t i = 0; i < images.size(); ++i) {
    cv::add(sum, images[i], sum, valid[i]);
    cv::add(count, 1.0, count, valid[i]);
  }
  cv::Mat3b out(size, cv::Vec3b(0, 0, 0));
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x)
      if (count(y, x) > 0) out(y, x) = cv::Vec3b(sum(y, x) / count(y, x));
  return out;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

struct ModelBuilder::Impl {
  Params params;
  std::string config_toml;
  FaceTemplate face_template;
  CanonicalGrid grid;
  FaceShape template_face;
  std::vector<cv::Point2f> template_landmarks_grid;
  FrontalizationShape template_frontal;
  FaceDetector detector;
  tbb::enumerable_thread_specific<FaceDetector> detectors;

  std::mutex mutex;
  std::vector<Candidate> candidates;
  RejectionCounts rejected;
  int multi_face = 0;
  std::map<std::string, double> seconds;

  explicit Impl(const Config& cfg)
      : params(cfg),
        config_toml(cfg.to_toml()),
        face_template(load_face_template(data_dir() / "template")),
        grid(CanonicalGrid::from_config(cfg, face_template)),
        template_face(template_shape(face_template, grid)),
        template_landmarks_grid(template_landmarks(face_template, grid)),
        template_frontal(frontalization_shape(template_face, template_landmarks_grid, grid)),
        detector(params.detect),
        detectors([this] { return detector.clone(); }) {}
};

ModelBuilder::ModelBuilder(const Config& cfg) : impl_(std::make_unique<Impl>(cfg)) {}
ModelBuilder::~ModelBuilder() = default;

int ModelBuilder::accepted() const {
  std::lock_guard lock(impl_->mutex);
  return static_cast<int>(impl_->candidates.size());
}

int ModelBuilder::multi_face() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->multi_face;
}

const std::map<std::string, double>& ModelBuilder::stage_seconds() const {
  return impl_->seconds;
}

std::string ModelBuilder::add_photo(int index, const std::string& name, const cv::Mat& bgr) {
  auto& P = impl_->params;
  cv::Mat1b gray;
  cv::cvtColor(bgr, gray, bgr.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  const auto det = impl_->detectors.local().detect_largest(gray);

  std::string reason;
  if (!det) {
    reason = rejection::kNoFace;
  } else if (det->box.width < P.min_face_px) {
    reason = rejection::kTinyFace;
  } else {
    // The fit is judged by how well a rigid template explains the 49 fiducials.
    const auto& T = impl_->template_frontal;
    std::vector<cv::Point3f> model;
    for (int i : kFiducialIndices) model.push_back(T.landmarks3d[i]);
    const auto image = fiducials49(det->landmarks);
    const Camera cam = Camera::for_image(bgr.size(), P.frontalize.focal_factor);
    const Pose pose = solve_pose(model, image, cam);
    const double iod =
        cv::norm(det->landmarks[ibug::kRightEyeOuter] - det->landmarks[ibug::kLeftEyeOuter]);
    const HeadAngles a = head_angles(pose);
    if (reprojection_rms(model, image, cam, pose) / std::max(iod, 1.0) > P.max_fit_error)
      reason = rejection::kBadFit;
    else if (std::abs(a.yaw) > P.max_angle_deg || std::abs(a.pitch) > P.max_angle_deg)
      reason = rejection::kTurnedAway;
  }

  std::lock_guard lock(impl_->mutex);
  if (det && det->faces > 1) ++impl_->multi_face;
  if (!reason.empty()) {
    ++impl_->rejected[reason];
    return reason;
  }
  // Keep a crop around the face: later rounds warp the photo again.
  const cv::Rect lm_box = cv::boundingRect(det->landmarks);
  const int margin = std::max(lm_box.width, lm_box.height) * 3 / 4;
  const cv::Rect crop = (lm_box + cv::Size(2 * margin, 2 * margin) - cv::Point(margin, margin)) &
                        cv::Rect(0, 0, bgr.cols, bgr.rows);
  Candidate c;
  c.index = index;
  c.name = name;
  if (bgr.channels() == 4)
    cv::cvtColor(bgr(crop), c.crop, cv::COLOR_BGRA2BGR);
  else
    c.crop = bgr(crop).clone();
  c.offset = crop.tl();
  c.photo_size = bgr.size();
  c.landmarks = det->landmarks;
  impl_->candidates.push_back(std::move(c));
  return "";
}

PersonaModel ModelBuilder::finish(const ProgressFn& progress, const std::atomic<bool>* cancel) {
  auto& I = *impl_;
  auto& P = I.params;
  auto check_cancel = [&] {
    if (cancel && cancel->load()) throw std::runtime_error("interrupted");
  };
  std::sort(I.candidates.begin(), I.candidates.end(),
            [](const Candidate& a, const Candidate& b) { return a.index < b.index; });
  const int n = static_cast<int>(I.candidates.size());
  const int needed = std::max(P.flow.rank + 1, 4);
  if (n < needed)
    throw std::runtime_error("only " + std::to_string(n) + " usable face photo" +
                             (n == 1 ? "" : "s") + ", at least " + std::to_string(needed) +
                             " are needed");

  const cv::Size gsize = I.grid.size();
  const cv::Mat1b& mask = I.template_face.mask;
  PersonaModel model;
  model.grid = I.grid;
  model.mask = mask.clone();
  model.rejected = I.rejected;
  model.params = I.config_toml;

  std::vector<cv::Mat1f> gray_crops(n);
  tbb::parallel_for(0, n, [&](int i) {
    cv::Mat1b g;
    cv::cvtColor(I.candidates[i].crop, g, cv::COLOR_BGR2GRAY);
    g.convertTo(gray_crops[i], CV_32F);
  });

  FrontalizationShape shape = I.template_frontal;
  std::vector<Frontalization> fronts(n);
  std::vector<FlowPhoto> flow_photos(n);
  std::vector<cv::Point2f> mean_fid(kLandmarks);
  PhotometricStereoResult ps;
  for (int round = 0; round < P.rounds; ++round) {
    const std::string tag = P.rounds > 1 ? " (round " + std::to_string(round + 1) + ")" : "";
    auto t0 = std::chrono::steady_clock::now();
    std::atomic<int> done{0};
    tbb::parallel_for(0, n, [&](int i) {
      const auto& c = I.candidates[i];
      fronts[i] = frontalize(c.landmarks, c.photo_size, shape, I.grid, P.frontalize);
      // The map is into the crop from here on.
      fronts[i].map -= cv::Scalar(c.offset.x, c.offset.y);
      if (progress) progress("frontalize" + tag, ++done, n);
    });
    I.seconds["frontalize"] += seconds_since(t0);
    check_cancel();

    // Non-rigid alignment: smooth TPS from the mean fiducials to each photo's (eq. 1).
    t0 = std::chrono::steady_clock::now();
    std::fill(mean_fid.begin(), mean_fid.end(), cv::Point2f(0, 0));
    for (const auto& f : fronts)
      for (int k = 0; k < kLandmarks; ++k) mean_fid[k] += f.fiducials[k] / n;
    const auto target = fiducials49(mean_fid);
    tbb::parallel_for(0, n, [&](int i) {
      const ThinPlateSpline tps(target, fiducials49(fronts[i].fiducials), P.tps_lambda);
      const cv::Mat2f tps_map = tps.map(gsize);
      FlowPhoto& fp = flow_photos[i];
      fp.source = gray_crops[i];
      cv::remap(fronts[i].map, fp.base_map, tps_map, cv::noArray(), cv::INTER_LINEAR,
                cv::BORDER_REPLICATE);
      cv::remap(fronts[i].visible, fp.base_valid, tps_map, cv::noArray(), cv::INTER_LINEAR,
                cv::BORDER_CONSTANT, 0);
      fp.displacement.release();
    });
    I.seconds["tps"] += seconds_since(t0);
    check_cancel();

    t0 = std::chrono::steady_clock::now();
    if (progress) progress("collection flow" + tag, 0, 1);
    collection_flow(flow_photos, mask, P.flow);
    if (progress) progress("collection flow" + tag, 1, 1);
    I.seconds["collection_flow"] += seconds_since(t0);
    check_cancel();

    // Mean shape by photometric stereo on the aligned stack ([14]).
    t0 = std::chrono::steady_clock::now();
    std::vector<cv::Mat1f> aligned(n);
    std::vector<cv::Mat1b> valid(n);
    tbb::parallel_for(0, n, [&](int i) { warp_flow_photo(flow_photos[i], aligned[i], valid[i]); });
    cv::Mat1f sum = cv::Mat1f::zeros(gsize), count = cv::Mat1f::zeros(gsize);
    for (int i = 0; i < n; ++i) {
      cv::add(sum, aligned[i], sum, valid[i]);
      cv::add(count, 1.0, count, valid[i]);
    }
    const cv::Mat1f mean = sum / cv::max(count, 1.0f);
    for (int i = 0; i < n; ++i) mean.copyTo(aligned[i], ~valid[i]);
    const cv::Mat3f template_normals = I.template_frontal.normals;
    ps = photometric_stereo(aligned, mask, template_normals, P.ps);

    // An ill-posed stack (one session, one light) leans on the template: the prior weight
    // and the normals move from the photos' towards the template's as conditioning drops.
    const double span = P.full_conditioning - P.min_conditioning;
    const double trust = span <= 0
                             ? (ps.conditioning >= P.full_conditioning ? 1.0 : 0.0)
                             : std::clamp((ps.conditioning - P.min_conditioning) / span, 0.0, 1.0);
    const double prior =
        P.prior_weight_ill_posed + trust * (P.prior_weight - P.prior_weight_ill_posed);
    cv::Mat3f normals(gsize);
    for (int y = 0; y < gsize.height; ++y)
      for (int x = 0; x < gsize.width; ++x) {
        const cv::Vec3f v = static_cast<float>(trust) * ps.normals(y, x) +
                            static_cast<float>(1 - trust) * template_normals(y, x);
        normals(y, x) = v / std::max(1e-6, cv::norm(v));
      }
    model.mean_depth = integrate_normals(normals, mask, I.template_face.depth, prior, I.grid);
    model.shape_from_photos = trust;
    I.seconds["photometric_stereo"] += seconds_since(t0);
    check_cancel();

    // [14]: the next round frontalizes with the person's own mean shape.
    shape = frontalization_shape(FaceShape{model.mean_depth, mask}, mean_fid, I.grid);
  }
  model.albedo = ps.albedo;
  model.conditioning = ps.conditioning;
  model.singular_values.assign(ps.singular_values.data(),
                               ps.singular_values.data() + ps.singular_values.size());
  model.mean_fiducials = mean_fid;

  // The texture bank and the stage averages of fig. 6.
  auto t0 = std::chrono::steady_clock::now();
  std::vector<cv::Mat3f> frontal(n), tps_aligned(n), dense(n);
  std::vector<cv::Mat1b> frontal_valid(n), tps_valid(n), dense_valid(n);
  std::vector<cv::Mat1f> gray(n);
  model.photos.resize(n);
  tbb::parallel_for(0, n, [&](int i) {
    const auto& c = I.candidates[i];
    const FlowPhoto& fp = flow_photos[i];
    cv::Mat3f crop;
    c.crop.convertTo(crop, CV_32FC3);
    cv::remap(crop, frontal[i], fronts[i].map, cv::noArray(), cv::INTER_LINEAR,
              cv::BORDER_REPLICATE);
    frontal_valid[i] = fronts[i].visible;
    cv::remap(crop, tps_aligned[i], fp.base_map, cv::noArray(), cv::INTER_LINEAR,
              cv::BORDER_REPLICATE);
    tps_valid[i] = fp.base_valid > 254;
    cv::Mat1f unused;
    warp_flow_photo(fp, unused, dense_valid[i]);
    cv::Mat2f map;
    cv::remap(fp.base_map, map, map_from_displacement(fp.displacement), cv::noArray(),
              cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::remap(crop, dense[i], map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::cvtColor(dense[i], gray[i], cv::COLOR_BGR2GRAY);

    AlignedPhoto& a = model.photos[i];
    a.source = c.name;
    dense[i].convertTo(a.texture, CV_8UC3);
    a.visible = dense_valid[i];
    a.fiducials = fronts[i].fiducials;
    fp.displacement.convertTo(a.flow, CV_16FC2);
    frontal[i].convertTo(a.frontal, CV_8UC3);
    a.frontal_visible = frontal_valid[i].clone();
    const HeadAngles h = head_angles(fronts[i].pose);
    a.angles = cv::Vec3f(h.yaw, h.pitch, h.roll);
  });
  model.average_frontal = weighted_average(frontal, frontal_valid);
  model.average_tps = weighted_average(tps_aligned, tps_valid);
  model.average_dense = weighted_average(dense, dense_valid);

  // Eq. 3 at the mean expression; unseen pixels of a photo take the dense average.
  cv::Mat3f dense_avg;
  model.average_dense.convertTo(dense_avg, CV_32FC3);
  std::vector<cv::Mat> filled(n);
  std::vector<std::vector<cv::Point2f>> fids(n);
  for (int i = 0; i < n; ++i) {
    filled[i] = dense[i].clone();
    dense_avg.copyTo(filled[i], ~dense_valid[i]);
    fids[i] = fiducials49(fronts[i].fiducials);
  }
  cv::Mat blend = blend_multiscale(filled, fids, fiducials49(mean_fid), P.levels, P.weights);
  blend.convertTo(model.average_multiscale, CV_8UC3);

  // The appearance subspace of the final aligned stack, stored over the full grid.
  std::vector<cv::Point> pixels;
  cv::findNonZero(mask, pixels);
  const int p = static_cast<int>(pixels.size());
  Eigen::MatrixXf M(n, p);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < p; ++k) M(i, k) = dense_valid[i](pixels[k]) ? gray[i](pixels[k]) : 0.f;
  // Unseen pixels take the mean of the photos that saw them, as in Collection Flow.
  for (int k = 0; k < p; ++k) {
    double s = 0;
    int c = 0;
    for (int i = 0; i < n; ++i)
      if (dense_valid[i](pixels[k])) s += M(i, k), ++c;
    for (int i = 0; i < n; ++i)
      if (!dense_valid[i](pixels[k])) M(i, k) = static_cast<float>(c ? s / c : 128.0);
  }
  const Subspace sub = low_rank_subspace(M, P.flow.rank);
  model.appearance_basis = cv::Mat1f::zeros(P.flow.rank, gsize.area());
  for (int r = 0; r < P.flow.rank; ++r)
    for (int k = 0; k < p; ++k)
      model.appearance_basis(r, pixels[k].y * gsize.width + pixels[k].x) = sub.basis(k, r);
  I.seconds["texture_bank"] += seconds_since(t0);
  return model;
}

}  // namespace persona
