#include "eval/evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "eval/requirements.hpp"

namespace persona::eval {
namespace {

using nlohmann::json;

/// A figure in the report: null when not measured, "inf" when infinite.
json figure(double v) {
  if (std::isnan(v)) return nullptr;
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return v;
}

double ratio(double num, double den) {
  if (std::isnan(num) || std::isnan(den)) return kNotMeasured;
  if (den == 0) return num == 0 ? 1.0 : std::numeric_limits<double>::infinity();
  return num / den;
}

/// Means of an output figure and its driver counterpart over the frames having both.
std::pair<double, double> paired_means(const std::vector<FrameRecord>& frames,
                                       double FaceFrame::*field) {
  std::vector<double> d, o;
  for (const auto& f : frames)
    if (!std::isnan(f.driver.*field) && !std::isnan(f.output.*field))
      d.push_back(f.driver.*field), o.push_back(f.output.*field);
  return {mean(o), mean(d)};
}

}  // namespace

StabilityStream::StabilityStream(const cv::Mat1b& face_mask, double detail_sigma)
    : face_mask_(face_mask), sigma_(detail_sigma) {}

StabilityStream::Step StabilityStream::push(const cv::Mat1b& gray, const cv::Mat1b& region,
                                            const cv::Mat3b& texture, const cv::Mat1b& visible) {
  Step s;
  if (!region.empty() && !prev_region_.empty() && prev_gray_.size() == gray.size()) {
    const cv::Mat1b both = region | prev_region_;
    s.motion = mean_abs_change(prev_gray_, gray, both);
    s.contrast = mean_gradient(gray, both);
  }
  prev_gray_ = gray.clone();
  prev_region_ = region.empty() ? cv::Mat1b() : region.clone();

  cv::Mat1f d;
  if (!texture.empty()) d = detail(texture, sigma_);
  if (!d.empty() && !detail_[0].empty() && !detail_[1].empty()) {
    const cv::Mat1b where = face_mask_ & visible_[0] & visible_[1] & visible;
    s.previous_flicker = flicker(detail_[0], detail_[1], d, where);
    s.previous_detail = rms(detail_[1], where);
  }
  detail_ = {detail_[1], d};
  visible_ = {visible_[1], texture.empty() ? cv::Mat1b() : visible.clone()};
  return s;
}

EvalParams EvalParams::from_config(const Config& cfg) {
  EvalParams p;
  p.still_std = cfg.real("eval.still_std", 0, 1);
  p.still_ratio = cfg.real("eval.still_ratio", 0, 1);
  return p;
}

nlohmann::json make_report(const std::vector<FrameRecord>& frames, const RunCounts& counts,
                           const EvalParams& params) {
  json r;
  json flags = json::array();
  r["frames"] = frames.size();
  if (counts.driver_frames != counts.output_frames)
    flags.push_back("frames: the driver has " + std::to_string(counts.driver_frames) +
                    " frames and the output " + std::to_string(counts.output_frames) +
                    "; the first " + std::to_string(frames.size()) + " were compared");

  // Frames where both faces were measured.
  std::vector<int> both;
  for (size_t i = 0; i < frames.size(); ++i)
    if (frames[i].driver.found && frames[i].output.found) both.push_back(static_cast<int>(i));

  std::vector<double> mouth_d, mouth_o, eye_d, eye_o;
  std::vector<std::vector<cv::Point2f>> lm_d, lm_o;
  std::vector<Pose> pose_d, pose_o;
  for (int i : both) {
    const auto fd = expression_features(frames[i].driver.grid_landmarks);
    const auto fo = expression_features(frames[i].output.grid_landmarks);
    mouth_d.push_back(fd.mouth), mouth_o.push_back(fo.mouth);
    eye_d.push_back(fd.eyes), eye_o.push_back(fo.eyes);
    lm_d.push_back(frames[i].driver.grid_landmarks),
        lm_o.push_back(frames[i].output.grid_landmarks);
    pose_d.push_back(frames[i].driver.pose), pose_o.push_back(frames[i].output.pose);
  }
  std::vector<double> mouth_diff(mouth_d.size());
  for (size_t i = 0; i < mouth_d.size(); ++i) mouth_diff[i] = mouth_o[i] - mouth_d[i];
  const Correlation mouth = correlate(mouth_d, mouth_o, params.still_std, params.still_ratio);
  const Correlation eyes = correlate(eye_d, eye_o, params.still_std, params.still_ratio);
  const auto residuals = expression_residuals(lm_d, lm_o);
  const bool measured = both.size() >= 2;
  const auto flag_still = [&](const Correlation& c, const std::string& key, const char* what) {
    if (!measured) return;
    if (c.output_still)
      flags.push_back(key + ": the output's " + what + " does not move (frozen output)");
    if (c.driver_still)
      flags.push_back(key + ": the driver's " + what + " does not move; nothing to correlate");
  };
  flag_still(mouth, "expression.mouth_corr", "mouth opening");
  flag_still(eyes, "expression.eye_corr", "eye opening");
  r["expression"] = {{"mouth_corr", figure(measured ? mouth.r : kNotMeasured)},
                     {"eye_corr", figure(measured ? eyes.r : kNotMeasured)},
                     {"mouth_gain", figure(measured ? mouth.gain : kNotMeasured)},
                     {"eye_gain", figure(measured ? eyes.gain : kNotMeasured)},
                     {"mouth_offset", figure(measured ? quantile(mouth_diff, 0.5) : kNotMeasured)},
                     {"mouth_ceiling", figure(measured ? mouth.ceiling : kNotMeasured)},
                     {"eye_ceiling", figure(measured ? eyes.ceiling : kNotMeasured)},
                     {"residual", figure(mean(residuals))},
                     {"mouth_frozen", measured && mouth.output_still},
                     {"eye_frozen", measured && eyes.output_still},
                     {"frames", both.size()}};

  const PoseErrors pe = pose_errors(pose_d, pose_o);
  const bool posed = !pe.deg.empty();
  r["pose"] = {{"median_deg", figure(quantile(pe.deg, 0.5))},
               {"p95_deg", figure(quantile(pe.deg, 0.95))},
               {"yaw_offset_deg", figure(posed ? pe.mean_offset.yaw : kNotMeasured)},
               {"pitch_offset_deg", figure(posed ? pe.mean_offset.pitch : kNotMeasured)},
               {"roll_offset_deg", figure(posed ? pe.mean_offset.roll : kNotMeasured)}};

  std::vector<double> margins;
  int nearer = 0;
  for (const auto& f : frames)
    if (!std::isnan(f.identity_puppet)) {
      margins.push_back(f.identity_driver - f.identity_puppet);
      nearer += f.identity_puppet < f.identity_driver;
    }
  r["identity"] = {
      {"puppet_share", figure(margins.empty() ? kNotMeasured : double(nearer) / margins.size())},
      {"margin_median", figure(quantile(margins, 0.5))},
      {"margin_p05", figure(quantile(margins, 0.05))},
      {"frames", margins.size()}};
  if (!counts.identity) flags.push_back("identity: not measured (no recogniser)");

  const auto [motion_o, motion_d] = paired_means(frames, &FaceFrame::motion);
  const auto [flicker_o, flicker_d] = paired_means(frames, &FaceFrame::flicker);
  const auto [contrast_o, contrast_d] = paired_means(frames, &FaceFrame::contrast);
  const auto [detail_o, detail_d] = paired_means(frames, &FaceFrame::detail);
  r["stability"] = {
      {"ratio", figure(ratio(motion_o, motion_d))},
      {"flicker", figure(ratio(flicker_o, flicker_d))},
      {"ratio_per_contrast", figure(ratio(motion_o / contrast_o, motion_d / contrast_d))},
      {"flicker_per_detail", figure(ratio(flicker_o / detail_o, flicker_d / detail_d))},
      {"output_motion", figure(motion_o)},
      {"driver_motion", figure(motion_d)},
      {"output_flicker", figure(flicker_o)},
      {"driver_flicker", figure(flicker_d)}};

  // PSNR of the mean squared error over all frames, so one perfect frame (infinite PSNR)
  // does not swallow the average.
  std::vector<double> mse, ssim, base_mse, base_ssim, mouth_mse, mouth_ssim;
  for (const auto& f : frames) {
    if (!std::isnan(f.self.mse)) mse.push_back(f.self.mse), ssim.push_back(f.self.ssim);
    if (!std::isnan(f.mouth.mse))
      mouth_mse.push_back(f.mouth.mse), mouth_ssim.push_back(f.mouth.ssim);
    if (!std::isnan(f.baseline.mse))
      base_mse.push_back(f.baseline.mse), base_ssim.push_back(f.baseline.ssim);
  }
  const auto psnr_of = [](const std::vector<double>& m) {
    return m.empty() ? kNotMeasured : psnr(mean(m));
  };
  r["self_reenactment"] = {{"psnr", figure(psnr_of(mse))},
                           {"ssim", figure(mean(ssim))},
                           {"baseline_psnr", figure(psnr_of(base_mse))},
                           {"baseline_ssim", figure(mean(base_ssim))},
                           {"mouth_psnr", figure(psnr_of(mouth_mse))},
                           {"mouth_ssim", figure(mean(mouth_ssim))},
                           {"frames", mse.size()}};
  if (counts.reference && counts.reference_frames != counts.driver_frames)
    flags.push_back("self_reenactment: the reference has " +
                    std::to_string(counts.reference_frames) + " frames and the driver " +
                    std::to_string(counts.driver_frames));

  // Realism: the seam's energy as a ratio of means over the frames (a frame whose driver is
  // smooth at the border would make a per-frame ratio explode), the others per frame.
  std::vector<double> seam_o, seam_d, colour, highlight;
  for (const auto& f : frames) {
    if (!std::isnan(f.seam.output))
      seam_o.push_back(f.seam.output), seam_d.push_back(f.seam.driver);
    if (!std::isnan(f.colour_de)) colour.push_back(f.colour_de);
    if (!std::isnan(f.highlight)) highlight.push_back(f.highlight);
  }
  r["realism"] = {{"seam", figure(ratio(mean(seam_o), mean(seam_d)))},
                  {"colour_de", figure(quantile(colour, 0.5))},
                  {"highlight", figure(ratio(mean(highlight), counts.photos_highlight))},
                  {"highlight_share", figure(mean(highlight))},
                  {"photos_highlight_share", figure(counts.photos_highlight)},
                  {"frames", seam_o.size()}};

  long fallback = 0;
  for (const auto& f : frames) fallback += f.driver.found && !f.output.found;
  const long dropped = std::max(0L, counts.driver_frames - counts.output_frames);
  long driver_faces = 0, output_faces = 0, ghosts = 0;
  for (const auto& f : frames) {
    driver_faces += f.driver.found, output_faces += f.output.found;
    ghosts += f.output.found && !f.driver.found;  // a puppet where the driver shows no face
  }
  r["coverage"] = {{"tracked", both.size()},
                   {"ghost", ghosts},
                   {"fallback", counts.stats_fallback.value_or(fallback)},
                   {"dropped", counts.stats_dropped.value_or(dropped)},
                   {"driver_faces", driver_faces},
                   {"output_faces", output_faces}};
  if (!frames.empty() && 2 * both.size() < frames.size())
    flags.push_back("coverage.tracked: faces were measured in only " + std::to_string(both.size()) +
                    " of " + std::to_string(frames.size()) + " frames");
  r["flags"] = flags;

  json per = json::array();
  size_t k = 0;  // index into the per-"both" series
  for (size_t i = 0; i < frames.size(); ++i) {
    const FrameRecord& f = frames[i];
    json p = {{"pts", f.pts}, {"driver_face", f.driver.found}, {"output_face", f.output.found}};
    if (k < both.size() && both[k] == static_cast<int>(i)) {
      const HeadAngles ad = head_angles(f.driver.pose), ao = head_angles(f.output.pose);
      p["mouth_driver"] = mouth_d[k], p["mouth_output"] = mouth_o[k];
      p["eye_driver"] = eye_d[k], p["eye_output"] = eye_o[k];
      p["residual"] = residuals[k], p["pose_deg"] = pe.deg[k];
      p["driver_angles"] = {ad.yaw, ad.pitch, ad.roll};
      p["output_angles"] = {ao.yaw, ao.pitch, ao.roll};
      ++k;
    }
    if (!std::isnan(f.identity_puppet))
      p["identity_margin"] = figure(f.identity_driver - f.identity_puppet);
    if (!std::isnan(f.self.mse)) p["psnr"] = figure(psnr(f.self.mse)), p["ssim"] = f.self.ssim;
    if (!std::isnan(f.mouth.mse))
      p["mouth_psnr"] = figure(psnr(f.mouth.mse)), p["mouth_ssim"] = f.mouth.ssim;
    if (!std::isnan(f.seam.output)) p["seam"] = figure(ratio(f.seam.output, f.seam.driver));
    if (!std::isnan(f.colour_de)) p["colour_de"] = f.colour_de;
    if (!std::isnan(f.highlight)) p["highlight"] = f.highlight;
    per.push_back(p);
  }
  r["per_frame"] = per;
  return r;
}

std::string report_table(const nlohmann::json& r) {
  std::string out;
  const auto row = [&](const char* label, const std::string& key, const char* unit) {
    const double v = report_value(r, key);
    char line[160];
    std::snprintf(line, sizeof line, "  %-34s %10s %s\n", label, format_figure(v).c_str(), unit);
    out += line;
  };
  out += "frames compared: " + std::to_string(r["frames"].get<long>()) + "\n";
  out += "expression\n";
  row("mouth opening correlation", "expression.mouth_corr", "");
  row("eye opening correlation", "expression.eye_corr", "");
  row("mouth opening gain (output/driver)", "expression.mouth_gain", "");
  row("eye opening gain (output/driver)", "expression.eye_gain", "");
  row("mouth opening offset (output-driver, median)", "expression.mouth_offset", "");
  row("mouth corr ceiling (driver noise)", "expression.mouth_ceiling", "");
  row("eye corr ceiling (driver noise)", "expression.eye_ceiling", "");
  row("residual (inter-ocular)", "expression.residual", "");
  out += "pose\n";
  row("error median", "pose.median_deg", "deg");
  row("error p95", "pose.p95_deg", "deg");
  row("yaw offset (output - driver)", "pose.yaw_offset_deg", "deg");
  out += "identity\n";
  row("output frames nearer the puppet", "identity.puppet_share", "");
  row("margin median (driver - puppet)", "identity.margin_median", "");
  out += "stability\n";
  row("motion ratio (output / driver)", "stability.ratio", "");
  row("flicker ratio (output / driver)", "stability.flicker", "");
  row("motion ratio per contrast", "stability.ratio_per_contrast", "");
  row("flicker ratio per detail", "stability.flicker_per_detail", "");
  out += "self-reenactment\n";
  row("PSNR in the face", "self_reenactment.psnr", "dB");
  row("SSIM in the face", "self_reenactment.ssim", "");
  row("baseline 1 PSNR", "self_reenactment.baseline_psnr", "dB");
  row("baseline 1 SSIM", "self_reenactment.baseline_ssim", "");
  row("PSNR in the mouth", "self_reenactment.mouth_psnr", "dB");
  row("SSIM in the mouth", "self_reenactment.mouth_ssim", "");
  out += "realism\n";
  row("seam (border gradient, output / driver)", "realism.seam", "");
  row("colour step at the border (dE00, output - driver)", "realism.colour_de", "");
  row("highlights (output / puppet photos)", "realism.highlight", "");
  out += "coverage\n";
  row("tracked", "coverage.tracked", "frames");
  row("ghost (output face, no driver face)", "coverage.ghost", "frames");
  row("fallback", "coverage.fallback", "frames");
  row("dropped", "coverage.dropped", "frames");
  for (const auto& f : r["flags"]) out += "flag: " + f.get<std::string>() + "\n";
  return out;
}

std::vector<int> best_median_worst(const std::vector<double>& values, bool lower_is_better) {
  std::vector<int> idx;
  for (size_t i = 0; i < values.size(); ++i)
    if (!std::isnan(values[i])) idx.push_back(static_cast<int>(i));
  if (idx.empty()) return {};
  std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) {
    return lower_is_better ? values[a] < values[b] : values[a] > values[b];
  });
  return {idx.front(), idx[idx.size() / 2], idx.back()};
}

}  // namespace persona::eval
