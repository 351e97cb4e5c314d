#include "cli/build_pipeline.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <optional>
#include <stdexcept>
#include <utility>

#include <tbb/info.h>
#include <tbb/parallel_pipeline.h>

#include "build/build_model.hpp"
#include "cli/interrupt.hpp"
#include "cli/progress.hpp"
#include "io/collection.hpp"

namespace persona::cli {
namespace {

std::string summary(const PersonaModel& m, const io::PhotoCollection& c) {
  int rejected = 0;
  std::string why;
  for (const auto& [reason, count] : m.rejected) {
    rejected += count;
    why += (why.empty() ? "" : ", ") + std::to_string(count) + " " + reason;
  }
  std::string s = std::to_string(m.photos.size()) + " accepted, " + std::to_string(rejected) +
                  " rejected" + (why.empty() ? "" : " (" + why + ")");
  if (c.duplicates()) s += ", " + std::to_string(c.duplicates()) + " near-duplicate frames skipped";
  if (c.unreadable()) s += ", " + std::to_string(c.unreadable()) + " unreadable files skipped";
  return s;
}

}  // namespace

BuiltModel build_model(const std::vector<std::filesystem::path>& inputs, const Config& cfg,
                       const std::string& what) {
  const auto& stop = install_interrupt_handler();
  // Every parameter is checked (in the builder) before the inputs are looked at.
  ModelBuilder builder(cfg);
  io::PhotoCollection collection(inputs, io::CollectionParams::from_config(cfg));
  ProgressBar bar;

  // Decode in order on one thread, detect in parallel.
  const int expected = collection.expected();
  int index = 0;
  std::atomic<int> seen{0};
  const auto t_detect = std::chrono::steady_clock::now();
  tbb::parallel_pipeline(
      2 * tbb::info::default_concurrency(),
      tbb::make_filter<void, std::optional<std::pair<int, io::CollectionPhoto>>>(
          tbb::filter_mode::serial_in_order,
          [&](tbb::flow_control& fc) -> std::optional<std::pair<int, io::CollectionPhoto>> {
            if (stop) {
              fc.stop();
              return std::nullopt;
            }
            auto p = collection.next();
            if (!p) {
              fc.stop();
              return std::nullopt;
            }
            return std::make_pair(index++, std::move(*p));
          }) &
          tbb::make_filter<std::optional<std::pair<int, io::CollectionPhoto>>, void>(
              tbb::filter_mode::parallel,
              [&](const std::optional<std::pair<int, io::CollectionPhoto>>& p) {
                if (!p) return;
                builder.add_photo(p->first, p->second.name, p->second.bgr);
                bar.update("detect", ++seen, std::max(expected, seen.load()));
              }));
  BuiltModel b;
  b.detect_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_detect).count();
  if (stop) throw Interrupted();
  if (builder.accepted() == 0)
    throw std::runtime_error("no usable face in " + std::to_string(seen.load()) +
                             " photos: nothing to build " + what + " from");
  try {
    b.model = builder.finish(
        [&](std::string_view stage, int done, int total) { bar.update(stage, done, total); },
        &stop);
  } catch (const std::exception&) {
    if (stop) throw Interrupted();
    throw;
  }
  if (stop) throw Interrupted();
  bar.finish();
  b.summary = summary(b.model, collection);
  b.photos = seen;
  b.multi_face = builder.multi_face();
  b.stage_seconds = builder.stage_seconds();
  return b;
}

}  // namespace persona::cli
