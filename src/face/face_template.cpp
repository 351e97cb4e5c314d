#include "face/face_template.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace persona {
namespace {

[[noreturn]] void bad(const std::filesystem::path& p, int line, const std::string& why) {
  throw std::runtime_error(p.string() + ":" + std::to_string(line) + ": " + why);
}

}  // namespace

FaceTemplate load_face_template(const std::filesystem::path& dir) {
  FaceTemplate t;
  const auto obj = dir / "canonical_face_model.obj";
  std::ifstream in(obj);
  if (!in) throw std::runtime_error(obj.string() + ": cannot read the face template");
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    std::istringstream ss(line);
    std::string tag;
    ss >> tag;
    if (tag == "v") {
      cv::Point3f v;
      if (!(ss >> v.x >> v.y >> v.z)) bad(obj, n, "bad vertex");
      t.vertices.push_back(v);
    } else if (tag == "f") {
      // Faces are "f v/vt v/vt v/vt"; only the vertex index matters for geometry.
      cv::Vec3i f;
      for (int k = 0; k < 3; ++k) {
        std::string item;
        if (!(ss >> item)) bad(obj, n, "face with fewer than 3 vertices");
        f[k] = std::stoi(item.substr(0, item.find('/'))) - 1;
      }
      t.triangles.push_back(f);
    }
  }
  if (t.vertices.empty() || t.triangles.empty()) bad(obj, 0, "no vertices or faces");
  for (const auto& f : t.triangles)
    for (int k = 0; k < 3; ++k)
      if (f[k] < 0 || f[k] >= static_cast<int>(t.vertices.size()))
        throw std::runtime_error(obj.string() + ": face index out of range");

  const auto map = dir / "ibug68_to_mediapipe468.txt";
  std::ifstream min(map);
  if (!min) throw std::runtime_error(map.string() + ": cannot read the landmark map");
  t.landmark_vertex.fill(-1);
  for (int n = 1; std::getline(min, line); ++n) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    int ibug = -1, vertex = -1;
    if (!(ss >> ibug >> vertex) || ibug < 0 || ibug >= kLandmarks || vertex < 0 ||
        vertex >= static_cast<int>(t.vertices.size()))
      bad(map, n, "expected 'ibug_index mesh_index'");
    t.landmark_vertex[ibug] = vertex;
  }
  for (int i = 0; i < kLandmarks; ++i)
    if (t.landmark_vertex[i] < 0) bad(map, 0, "landmark " + std::to_string(i) + " is not mapped");
  return t;
}

}  // namespace persona
