#include "io/model_file.hpp"

#include <cfloat>
#include <climits>
#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>

#include <zlib.h>

#include "io/atomic_file.hpp"

namespace persona::io {
namespace {

constexpr char kMagic[8] = {'\x89', 'P', 'E', 'R', 'S', 'O', 'N', 'A'};

/// Appends plain values and matrices to a byte buffer.
class Writer {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const char*>(&v);
    buf_.append(p, sizeof(T));
  }
  void put_string(const std::string& s) {
    put<std::uint64_t>(s.size());
    buf_.append(s);
  }
  void put_mat(const cv::Mat& m) {
    const cv::Mat c = m.isContinuous() ? m : m.clone();
    put<std::int32_t>(c.type());
    put<std::int32_t>(c.rows);
    put<std::int32_t>(c.cols);
    buf_.append(reinterpret_cast<const char*>(c.data), c.total() * c.elemSize());
  }
  const std::string& bytes() const { return buf_; }

 private:
  std::string buf_;
};

/// Reads them back, refusing to run past the end.
class Reader {
 public:
  Reader(const std::string& buf, const std::string& file) : buf_(buf), file_(file) {}
  template <class T>
  T get() {
    T v;
    need(sizeof(T));
    std::memcpy(&v, buf_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    need(n);
    std::string s = buf_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  cv::Mat get_mat(int type, int rows, int cols) {
    const auto t = get<std::int32_t>(), r = get<std::int32_t>(), c = get<std::int32_t>();
    if (t != type || r != rows || c != cols || r < 0 || c < 0)
      throw std::runtime_error(file_ + ": corrupt model (array of unexpected shape)");
    // Checked against the payload before anything is allocated for it.
    const size_t n = static_cast<size_t>(r) * static_cast<size_t>(c) * CV_ELEM_SIZE(t);
    need(n);
    cv::Mat m(r, c, t);
    std::memcpy(m.data, buf_.data() + pos_, n);
    pos_ += n;
    return m;
  }
  bool at_end() const { return pos_ == buf_.size(); }

 private:
  void need(size_t n) const {
    if (n > buf_.size() - pos_)
      throw std::runtime_error(file_ + ": corrupt model (payload too short)");
  }
  const std::string& buf_;
  std::string file_;
  size_t pos_ = 0;
};

void put_points(Writer& w, const std::vector<cv::Point2f>& pts) {
  w.put<std::uint32_t>(pts.size());
  for (const auto& p : pts) w.put(p.x), w.put(p.y);
}

// Header numbers are range-checked before they are narrowed: nlohmann's get<int>() of 4e29
// or a float of 1e300 is an undefined conversion, not an error.
int header_int(const nlohmann::json& v, const std::string& file) {
  if (v.is_number_unsigned() && v.get<std::uint64_t>() <= INT_MAX)
    return static_cast<int>(v.get<std::uint64_t>());
  if (v.is_number_integer() && !v.is_number_unsigned() && v.get<std::int64_t>() >= INT_MIN &&
      v.get<std::int64_t>() <= INT_MAX)
    return static_cast<int>(v.get<std::int64_t>());
  throw std::runtime_error(file + ": corrupt model (header number " + v.dump() + " is not an int)");
}

std::vector<cv::Point2f> get_points(Reader& r, const std::string& file) {
  const auto n = r.get<std::uint32_t>();
  if (n != static_cast<std::uint32_t>(kLandmarks))
    throw std::runtime_error(file + ": corrupt model (" + std::to_string(n) + " fiducials)");
  std::vector<cv::Point2f> pts(n);
  for (auto& p : pts) p.x = r.get<float>(), p.y = r.get<float>();
  return pts;
}

template <class T>
void append_raw(std::string& s, const T& v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

}  // namespace

nlohmann::json model_header(const PersonaModel& m) {
  nlohmann::json rejected = nlohmann::json::object();
  int rejected_total = 0;
  for (const auto& [reason, count] : m.rejected) rejected[reason] = count, rejected_total += count;
  return {{"format_version", m.format_version},
          {"grid", {m.grid.width, m.grid.height}},
          {"px_per_cm", m.grid.px_per_cm},
          {"origin", {m.grid.origin_u, m.grid.origin_v}},
          {"photos", m.photos.size()},
          {"rejected", rejected_total},
          {"rejected_by_reason", rejected},
          {"rank", m.appearance_basis.rows},
          {"singular_values", m.singular_values},
          {"conditioning", m.conditioning},
          {"shape_from_photos", m.shape_from_photos},
          {"synthetic_media_tool", "persona"},
          {"params", m.params}};
}

void write_model(const PersonaModel& m, const std::filesystem::path& path) {
  Writer w;
  w.put_mat(m.mask);
  w.put_mat(m.mean_depth);
  w.put_mat(m.albedo);
  put_points(w, m.mean_fiducials);
  w.put_mat(m.appearance_basis);
  for (const cv::Mat3b* a :
       {&m.average_frontal, &m.average_tps, &m.average_dense, &m.average_multiscale})
    w.put_mat(*a);
  w.put<std::uint32_t>(m.photos.size());
  for (size_t i = 0; i < m.photos.size(); ++i)
    if (m.photos[i].frontal.size() != m.mask.size() ||
        m.photos[i].frontal_visible.size() != m.mask.size())
      throw std::invalid_argument(path.string() + ": photo " + std::to_string(i) +
                                  " lacks its frontalized image (format 2 stores it)");
  for (const auto& p : m.photos) {
    w.put_string(p.source);
    w.put_mat(p.texture);
    w.put_mat(p.visible);
    put_points(w, p.fiducials);
    w.put_mat(p.flow);
    for (int k = 0; k < 3; ++k) w.put(p.angles[k]);
    w.put_mat(p.frontal);
    w.put_mat(p.frontal_visible);
  }
  const std::string& raw = w.bytes();

  uLongf packed_size = compressBound(raw.size());
  std::string packed(packed_size, '\0');
  if (compress2(reinterpret_cast<Bytef*>(packed.data()), &packed_size,
                reinterpret_cast<const Bytef*>(raw.data()), raw.size(), 1) != Z_OK)
    throw std::runtime_error(path.string() + ": compression failed");
  packed.resize(packed_size);

  nlohmann::json h = model_header(m);
  h["format_version"] = PersonaModel::kFormatVersion;
  const std::string header = h.dump();
  std::string file(kMagic, sizeof kMagic);
  append_raw(file, PersonaModel::kFormatVersion);
  append_raw(file, static_cast<std::uint32_t>(header.size()));
  file += header;
  append_raw(file, static_cast<std::uint64_t>(raw.size()));
  append_raw(file, static_cast<std::uint64_t>(packed.size()));
  file += packed;
  const auto crc = static_cast<std::uint32_t>(
      crc32(0, reinterpret_cast<const Bytef*>(file.data()), file.size()));
  append_raw(file, crc);

  AtomicFile out(path);
  {
    std::ofstream os(out.temp_path(), std::ios::binary | std::ios::trunc);
    os.write(file.data(), static_cast<std::streamsize>(file.size()));
    os.flush();
    if (!os) throw std::runtime_error(path.string() + ": write failed (disk full?)");
  }
  out.commit();
}

PersonaModel read_model(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(name + ": cannot open model file");
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (file.size() < sizeof kMagic || std::memcmp(file.data(), kMagic, sizeof kMagic) != 0)
    throw std::runtime_error(name + ": not a persona model (bad magic)");
  size_t pos = sizeof kMagic;
  auto take = [&](size_t n) {
    if (n > file.size() - pos)
      throw std::runtime_error(name + ": truncated model file (" + std::to_string(file.size()) +
                               " bytes)");
    const size_t at = pos;
    pos += n;
    return at;
  };
  auto u32 = [&] {
    std::uint32_t v;
    std::memcpy(&v, file.data() + take(4), 4);
    return v;
  };
  auto u64 = [&] {
    std::uint64_t v;
    std::memcpy(&v, file.data() + take(8), 8);
    return v;
  };
  const std::uint32_t version = u32();
  if (version > PersonaModel::kFormatVersion)
    throw std::runtime_error(name + ": model format version " + std::to_string(version) +
                             " is newer than this persona reads (" +
                             std::to_string(PersonaModel::kFormatVersion) + "); upgrade persona");
  if (version < 1) throw std::runtime_error(name + ": unknown model format version 0");
  const std::uint32_t header_size = u32();
  const size_t header_at = take(header_size);
  const std::uint64_t raw_size = u64(), packed_size = u64();
  const size_t packed_at = take(packed_size);
  const size_t crc_at = take(4);
  std::uint32_t crc;
  std::memcpy(&crc, file.data() + crc_at, 4);
  if (pos != file.size()) throw std::runtime_error(name + ": corrupt model (trailing bytes)");
  if (crc !=
      static_cast<std::uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(file.data()), crc_at)))
    throw std::runtime_error(name + ": corrupt model (checksum mismatch)");

  // The checksum holds, so a failure below is a writer bug or a foreign writer.
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(file.substr(header_at, header_size));
  } catch (const std::exception&) {
    throw std::runtime_error(name + ": corrupt model (unreadable header)");
  }
  // deflate expands at most 1032:1: a larger claim is damage, not something to allocate for.
  if (raw_size > (std::uint64_t{1} << 34) || raw_size / 1032 > packed_size)
    throw std::runtime_error(name + ": corrupt model (payload size)");
  std::string raw(raw_size, '\0');
  uLongf got = raw_size;
  if (uncompress(reinterpret_cast<Bytef*>(raw.data()), &got,
                 reinterpret_cast<const Bytef*>(file.data() + packed_at), packed_size) != Z_OK ||
      got != raw_size)
    throw std::runtime_error(name + ": corrupt model (payload does not decompress)");

  PersonaModel m;
  m.format_version = version;
  int rank = 0, photos = 0;
  try {
    const auto grid = header.at("grid");
    m.grid.width = header_int(grid.at(0), name);
    m.grid.height = header_int(grid.at(1), name);
    m.grid.px_per_cm = header.at("px_per_cm").get<double>();
    m.grid.origin_u = header.at("origin").at(0).get<double>();
    m.grid.origin_v = header.at("origin").at(1).get<double>();
    for (const double s : header.at("singular_values").get<std::vector<double>>()) {
      if (!(std::abs(s) <= FLT_MAX))
        throw std::runtime_error(name + ": corrupt model (singular value " + std::to_string(s) +
                                 ")");
      m.singular_values.push_back(static_cast<float>(s));
    }
    m.conditioning = header.at("conditioning").get<double>();
    m.shape_from_photos = header.at("shape_from_photos").get<double>();
    m.params = header.at("params").get<std::string>();
    for (auto& [reason, count] : header.at("rejected_by_reason").items())
      m.rejected[reason] = header_int(count, name);
    rank = header.contains("rank") ? header_int(header.at("rank"), name) : 0;
    photos = header.contains("photos") ? header_int(header.at("photos"), name) : 0;
  } catch (const nlohmann::json::exception&) {
    throw std::runtime_error(name + ": corrupt model (header lacks a field)");
  }
  const int W = m.grid.width, H = m.grid.height;
  if (W < 1 || H < 1 || W > 4096 || H > 4096)
    throw std::runtime_error(name + ": corrupt model (grid size)");
  Reader r(raw, name);
  m.mask = r.get_mat(CV_8UC1, H, W);
  m.mean_depth = r.get_mat(CV_32FC1, H, W);
  m.albedo = r.get_mat(CV_32FC1, H, W);
  m.mean_fiducials = get_points(r, name);
  if (rank < 1 || rank > kMaxAppearanceRank)
    throw std::runtime_error(name + ": corrupt model (appearance rank " + std::to_string(rank) +
                             ")");
  m.appearance_basis = r.get_mat(CV_32FC1, rank, W * H);
  for (cv::Mat3b* a : {&m.average_frontal, &m.average_tps, &m.average_dense, &m.average_multiscale})
    *a = r.get_mat(CV_8UC3, H, W);
  if (r.get<std::uint32_t>() != static_cast<std::uint32_t>(photos) || photos < 0)
    throw std::runtime_error(name + ": corrupt model (photo count)");
  m.photos.resize(photos);
  for (auto& p : m.photos) {
    p.source = r.get_string();
    p.texture = r.get_mat(CV_8UC3, H, W);
    p.visible = r.get_mat(CV_8UC1, H, W);
    p.fiducials = get_points(r, name);
    p.flow = r.get_mat(CV_16FC2, H, W);
    for (int k = 0; k < 3; ++k) p.angles[k] = r.get<float>();
    if (version >= 2) {
      p.frontal = r.get_mat(CV_8UC3, H, W);
      p.frontal_visible = r.get_mat(CV_8UC1, H, W);
    }
  }
  if (!r.at_end()) throw std::runtime_error(name + ": corrupt model (payload too long)");
  return m;
}

}  // namespace persona::io
