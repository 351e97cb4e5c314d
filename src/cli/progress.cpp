#include "cli/progress.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <mutex>

#include <unistd.h>

namespace persona::cli {
namespace {
std::mutex g_mutex;

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

ProgressBar::ProgressBar() : enabled_(::isatty(STDERR_FILENO) == 1) {}
ProgressBar::~ProgressBar() {
  finish();
}

void ProgressBar::update(std::string_view stage, int done, int total) {
  if (!enabled_) return;
  std::lock_guard lock(g_mutex);
  const double t = now();
  if (stage == last_stage_ && done < total && t - last_draw_ < 0.1) return;
  last_draw_ = t;
  last_stage_ = stage;
  constexpr int kWidth = 30;
  const int filled = total > 0 ? std::clamp(done * kWidth / total, 0, kWidth) : 0;
  std::fprintf(stderr, "\r\033[K%.*s [%.*s%*s] %d/%d", static_cast<int>(stage.size()), stage.data(),
               filled, "##############################", kWidth - filled, "", done, total);
  std::fflush(stderr);
}

void ProgressBar::finish() {
  if (!enabled_ || last_stage_.empty()) return;
  std::lock_guard lock(g_mutex);
  std::fprintf(stderr, "\r\033[K");
  std::fflush(stderr);
  last_stage_.clear();
}

}  // namespace persona::cli
