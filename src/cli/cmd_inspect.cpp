// persona inspect MODEL: what a model holds, as text, JSON, a picture sheet or a mesh.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cli/command.hpp"
#include "face/canonical.hpp"
#include "face/face_template.hpp"
#include "face/grid_mesh.hpp"
#include "io/atomic_file.hpp"
#include "io/model_file.hpp"

namespace persona::cli {
namespace {

struct InspectOptions {
  std::filesystem::path model;
  bool json = false;
  std::filesystem::path sheet, mesh;
};

void write_file(const std::filesystem::path& path, const std::string& bytes) {
  io::AtomicFile out(path);
  std::ofstream os(out.temp_path(), std::ios::binary);
  os.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  os.close();
  if (!os) throw std::runtime_error(path.string() + ": write failed");
  out.commit();
}

void write_png(const std::filesystem::path& path, const cv::Mat& img) {
  std::vector<uchar> png;
  cv::imencode(".png", img, png);
  write_file(path, std::string(png.begin(), png.end()));
}

cv::Mat3b labelled(const cv::Mat& img, const std::string& label) {
  cv::Mat3b out;
  if (img.channels() == 1)
    cv::cvtColor(img, out, cv::COLOR_GRAY2BGR);
  else
    out = img.clone();
  cv::Mat3b framed(out.rows + 22, out.cols, cv::Vec3b(255, 255, 255));
  out.copyTo(framed(cv::Rect(0, 22, out.cols, out.rows)));
  cv::putText(framed, label, {4, 16}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  return framed;
}

cv::Mat3b hstack(const std::vector<cv::Mat3b>& tiles, int gap = 6) {
  int w = 0, h = 0;
  for (const auto& t : tiles) w += t.cols + gap, h = std::max(h, t.rows);
  cv::Mat3b out(h, std::max(1, w - gap), cv::Vec3b(255, 255, 255));
  int x = 0;
  for (const auto& t : tiles) {
    t.copyTo(out(cv::Rect(x, 0, t.cols, t.rows)));
    x += t.cols + gap;
  }
  return out;
}

cv::Mat3b vstack(const std::vector<cv::Mat3b>& rows, int gap = 10) {
  int w = 0, h = 0;
  for (const auto& r : rows) h += r.rows + gap, w = std::max(w, r.cols);
  cv::Mat3b out(std::max(1, h - gap), w, cv::Vec3b(255, 255, 255));
  int y = 0;
  for (const auto& r : rows) {
    r.copyTo(out(cv::Rect(0, y, r.cols, r.rows)));
    y += r.rows + gap;
  }
  return out;
}

/// The paper's fig. 6 averages, the shaded mean depth beside the template's, and a contact
/// sheet of aligned photos with their fiducials.
cv::Mat3b make_sheet(const PersonaModel& m) {
  const FaceTemplate t = load_face_template(data_dir() / "template");
  const FaceShape tmpl = template_shape(t, m.grid);
  std::vector<cv::Mat3b> rows;
  rows.push_back(
      hstack({labelled(m.average_frontal, "frontalized"), labelled(m.average_tps, "+ TPS"),
              labelled(m.average_dense, "+ collection flow"),
              labelled(m.average_multiscale, "multi-scale (eq. 3)"),
              labelled(shade_depth(m.mean_depth, m.mask, m.grid), "mean shape"),
              labelled(shade_depth(tmpl.depth, tmpl.mask, m.grid), "template")}));
  constexpr int kColumns = 10, kMaxPhotos = 40;
  const int n = std::min<int>(kMaxPhotos, m.photos.size());
  std::vector<cv::Mat3b> tiles;
  for (int k = 0; k < n; ++k) {
    // Spread the shown photos over the whole collection.
    const auto& p = m.photos[static_cast<size_t>(k) * m.photos.size() / n];
    cv::Mat3b img = p.texture.clone();
    for (const auto& f : p.fiducials) cv::circle(img, f, 1, {0, 255, 0}, cv::FILLED, cv::LINE_AA);
    cv::resize(img, img, {}, 0.5, 0.5, cv::INTER_AREA);
    tiles.push_back(img);
  }
  for (int k = 0; k < n; k += kColumns)
    rows.push_back(hstack({tiles.begin() + k, tiles.begin() + std::min(n, k + kColumns)}, 2));
  return vstack(rows);
}

void write_mesh(const PersonaModel& m, const std::filesystem::path& path) {
  const GridMesh mesh = grid_mesh(m.mean_depth, m.mask, m.grid);
  const std::string note = "persona mean shape (cm) from " + std::to_string(m.photos.size()) +
                           " photos; synthetic data made by persona";
  std::ostringstream os;
  if (path.extension() == ".ply") {
    os << "ply\nformat ascii 1.0\ncomment " << note << "\nelement vertex " << mesh.vertices.size()
       << "\nproperty float x\nproperty float y\nproperty float z\n"
          "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face "
       << mesh.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      const auto& v = mesh.vertices[i];
      const cv::Vec3b c = m.average_multiscale(cv::Point(mesh.grid_uv[i]));
      os << v.x << ' ' << v.y << ' ' << v.z << ' ' << int(c[2]) << ' ' << int(c[1]) << ' '
         << int(c[0]) << '\n';
    }
    for (const auto& t : mesh.triangles) os << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
  } else {
    // OBJ with a material whose texture is the multi-scale average, written beside it.
    const auto stem = path.stem().string();
    os << "# " << note << "\nmtllib " << stem << ".mtl\nusemtl face\n";
    for (const auto& v : mesh.vertices) os << "v " << v.x << ' ' << v.y << ' ' << v.z << '\n';
    for (const auto& uv : mesh.grid_uv)
      os << "vt " << (uv.x + 0.5f) / m.grid.width << ' ' << 1 - (uv.y + 0.5f) / m.grid.height
         << '\n';
    for (const auto& t : mesh.triangles)
      os << "f " << t[0] + 1 << '/' << t[0] + 1 << ' ' << t[1] + 1 << '/' << t[1] + 1 << ' '
         << t[2] + 1 << '/' << t[2] + 1 << '\n';
    write_file(path.parent_path() / (stem + ".mtl"),
               "newmtl face\nKd 1 1 1\nmap_Kd " + stem + ".png\n");
    write_png(path.parent_path() / (stem + ".png"), m.average_multiscale);
  }
  write_file(path, os.str());
}

void run_inspect(const InspectOptions& o) {
  const PersonaModel m = io::read_model(o.model);
  const auto header = io::model_header(m);
  if (o.json) {
    std::printf("%s\n", header.dump(2).c_str());
  } else {
    std::printf("%s: persona model, format %u%s\n", o.model.string().c_str(), m.format_version,
                m.format_version < 2 ? " (no frontalized photos: rebuild it for "
                                       "texture.mode = \"expression\")"
                                     : "");
    std::printf("  grid %dx%d at %.1f px/cm\n", m.grid.width, m.grid.height, m.grid.px_per_cm);
    std::printf("  %zu photos in the texture bank, %d rejected\n", m.photos.size(),
                header["rejected"].get<int>());
    for (const auto& [reason, count] : m.rejected)
      std::printf("    %d %s\n", count, reason.c_str());
    std::printf(
        "  lighting conditioning %.3f: the mean shape is %.0f %% from the photos, %.0f %% "
        "from the template\n",
        m.conditioning, 100 * m.shape_from_photos, 100 * (1 - m.shape_from_photos));
    double lo, hi;
    cv::minMaxLoc(m.mean_depth, &lo, &hi, nullptr, nullptr, m.mask);
    std::printf("  mean depth %.2f to %.2f cm\n", lo, hi);
  }
  if (!o.sheet.empty()) {
    write_png(o.sheet, make_sheet(m));
  }
  if (!o.mesh.empty()) write_mesh(m, o.mesh);
}

}  // namespace

void add_inspect_command(CLI::App& app) {
  auto opts = std::make_shared<InspectOptions>();
  CLI::App* cmd = app.add_subcommand("inspect", "Show what a persona model holds");
  cmd->add_option("model", opts->model, "Model file")->required();
  cmd->add_flag("--json", opts->json, "Print the model's header as JSON");
  cmd->add_option("--sheet", opts->sheet, "Write a PNG sheet: averages per stage, shape, photos");
  cmd->add_option("--mesh", opts->mesh, "Export the textured mean shape (.obj or .ply)");
  cmd->callback([opts] { run_inspect(*opts); });
}

}  // namespace persona::cli
