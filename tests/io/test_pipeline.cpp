// The flow graph alone, with synthetic sources, stages and sinks.
#include <atomic>
#include <chrono>
#include <random>
#include <stdexcept>
#include <thread>

#include <catch2/catch.hpp>

#include "filters/passthrough.hpp"
#include "filters/pipeline.hpp"

using namespace persona;
using namespace std::chrono_literals;

namespace {

// A stage that takes `work` per frame, serial or not, and can fail on one frame.
class Sleeper final : public Stage {
 public:
  Sleeper(std::chrono::microseconds work, bool serial, bool jitter = false, int fail_at = -1)
      : work_(work), serial_(serial), jitter_(jitter), fail_at_(fail_at) {}
  std::string name() const override { return "sleeper"; }
  bool serial() const override { return serial_; }
  FrameFormat configure(const FrameFormat& in) override { return in; }
  void process(FrameRecord& f) override {
    if (f.index == fail_at_)
      throw std::runtime_error("stage failed at frame " + std::to_string(f.index));
    // Random durations make a parallel stage finish frames out of order.
    const auto d = jitter_ ? work_ * (1 + static_cast<int>(f.pts * 7919 % 5)) : work_;
    std::this_thread::sleep_for(d);
  }

 private:
  std::chrono::microseconds work_;
  bool serial_, jitter_;
  int fail_at_;
};

FrameSource counting_source(int frames, std::chrono::microseconds interval = 0us) {
  return [frames, interval, n = 0](FrameRecord& r) mutable {
    if (n == frames) return false;
    if (interval > 0us) std::this_thread::sleep_for(interval);
    r.image = cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(n % 256));
    r.pts = n++;
    r.arrival = FrameClock::now();
    return true;
  };
}

std::vector<std::unique_ptr<Stage>> stages_of(std::unique_ptr<Stage> a,
                                              std::unique_ptr<Stage> b = nullptr) {
  std::vector<std::unique_ptr<Stage>> v;
  v.push_back(std::move(a));
  if (b) v.push_back(std::move(b));
  return v;
}

}  // namespace

// Two serial stages that meet: the second holds frame 0 until the first has started
// frame 1, which only a graph running them on two threads at once lets happen.
class Meeting {
 public:
  void first_started(std::int64_t index) {
    if (index == 1) met_ = true;
  }
  /// false when the first stage never started frame 1 within the wait.
  bool second_waits(std::int64_t index) {
    if (index != 0) return true;
    const auto until = std::chrono::steady_clock::now() + 10s;
    while (!met_ && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(1ms);
    return met_;
  }

 private:
  std::atomic<bool> met_{false};
};

class MeetingStage final : public Stage {
 public:
  MeetingStage(Meeting& m, bool first, std::atomic<bool>& missed)
      : m_(m), first_(first), missed_(missed) {}
  std::string name() const override { return first_ ? "first" : "second"; }
  bool serial() const override { return true; }
  FrameFormat configure(const FrameFormat& in) override { return in; }
  void process(FrameRecord& f) override {
    if (first_)
      m_.first_started(f.index);
    else if (!m_.second_waits(f.index))
      missed_ = true;
  }

 private:
  Meeting& m_;
  bool first_;
  std::atomic<bool>& missed_;
};

TEST_CASE("file policy: serial stages work on different frames at the same time", "[pipeline]") {
  if (std::thread::hardware_concurrency() < 2) {
    WARN("one core: nothing can overlap, not tested");
    return;
  }
  Meeting meeting;
  std::atomic<bool> missed{false};
  Pipeline p(stages_of(std::make_unique<MeetingStage>(meeting, true, missed),
                       std::make_unique<MeetingStage>(meeting, false, missed)),
             {SourcePolicy::file, 4, "decode", "encode"});
  p.configure({64, 48, 25});
  const RunStats& s = p.run(
      counting_source(8), [](const FrameRecord&) {}, [] { return false; });
  REQUIRE(s.frames_out == 8);
  REQUIRE_FALSE(missed);
}

TEST_CASE("file policy: every frame comes out once, in order, through parallel stages",
          "[pipeline]") {
  Pipeline p(stages_of(std::make_unique<Sleeper>(200us, false, true),
                       std::make_unique<Sleeper>(100us, true)),
             {SourcePolicy::file, 6, "decode", "encode"});
  REQUIRE(p.configure({64, 48, 25}).width == 64);
  std::vector<std::int64_t> seen;
  const RunStats& s = p.run(
      counting_source(300), [&](const FrameRecord& r) { seen.push_back(r.pts); },
      [] { return false; });
  REQUIRE(s.frames_in == 300);
  REQUIRE(s.frames_out == 300);
  REQUIRE(s.frames_dropped == 0);
  REQUIRE(seen.size() == 300);
  for (std::size_t i = 0; i < seen.size(); ++i) REQUIRE(seen[i] == static_cast<std::int64_t>(i));
  REQUIRE(s.stages.size() == 4);  // decode, two stages, encode
  REQUIRE(s.stages[0].name == "decode");
  REQUIRE(s.stages[3].name == "encode");
}

TEST_CASE(
    "live policy: a source faster than the graph drops stale frames, latency stays "
    "bounded, order holds",
    "[pipeline]") {
  constexpr int kInFlight = 2;
  constexpr auto kStage = 8ms;
  Pipeline p(stages_of(std::make_unique<Sleeper>(kStage, true)),
             {SourcePolicy::live, kInFlight, "capture", "write"});
  p.configure({64, 48, 500});
  std::int64_t last = -1;
  bool ordered = true;
  const RunStats& s = p.run(
      counting_source(400, 1ms),
      [&](const FrameRecord& r) {
        ordered = ordered && r.pts > last;
        last = r.pts;
      },
      [] { return false; });
  REQUIRE(ordered);
  REQUIRE(s.frames_in == 400);
  REQUIRE(s.frames_dropped > 0);
  REQUIRE(s.frames_out + s.frames_dropped == s.frames_in);
  // A file policy would queue the whole backlog (latency growing to ~400 x 1 ms); here a
  // frame waits for at most the frames in flight ahead of it, plus its own stage. The bound
  // allows for a slow, shared machine: it is an order of magnitude below the backlog.
  const double bound_ms =
      (kInFlight + 1) * std::chrono::duration<double, std::milli>(kStage).count();
  REQUIRE(s.latency_ms.p99 < 3 * bound_ms);
}

TEST_CASE("a failing stage ends the run with its error after the graph drains", "[pipeline]") {
  Pipeline p(stages_of(std::make_unique<Sleeper>(0us, true, false, 10)),
             {SourcePolicy::file, 4, "decode", "encode"});
  p.configure({64, 48, 25});
  int written = 0;
  REQUIRE_THROWS_WITH(
      p.run(
          counting_source(100), [&](const FrameRecord&) { ++written; }, [] { return false; }),
      "stage failed at frame 10");
  REQUIRE(written == 10);
  REQUIRE(p.stats().frames_out == 10);
}

TEST_CASE("a failing source still gets the frames before the failure written", "[pipeline]") {
  Pipeline p(stages_of(std::make_unique<Passthrough>()),
             {SourcePolicy::file, 4, "decode", "encode"});
  p.configure({64, 48, 25});
  auto inner = counting_source(50);
  int written = 0;
  REQUIRE_THROWS_WITH(p.run(
                          [&](FrameRecord& r) {
                            if (!inner(r))
                              throw std::runtime_error("input.mp4: the file is cut short");
                            return true;
                          },
                          [&](const FrameRecord&) { ++written; }, [] { return false; }),
                      "input.mp4: the file is cut short");
  REQUIRE(written == 50);
}

TEST_CASE("stop ends the input and drains what is in flight", "[pipeline]") {
  Pipeline p(stages_of(std::make_unique<Sleeper>(1ms, true)),
             {SourcePolicy::file, 4, "decode", "encode"});
  p.configure({64, 48, 25});
  std::atomic<int> written{0};
  const RunStats& s = p.run(
      counting_source(1000), [&](const FrameRecord&) { ++written; }, [&] { return written >= 20; });
  REQUIRE(s.frames_out == s.frames_in);
  REQUIRE(s.frames_out < 1000);
}

TEST_CASE("percentiles are nearest-rank", "[pipeline]") {
  std::vector<double> v;
  for (int i = 1; i <= 100; ++i) v.push_back(i);
  const Percentiles p = percentiles(v);
  REQUIRE(p.p50 == 50);
  REQUIRE(p.p95 == 95);
  REQUIRE(p.p99 == 99);
  REQUIRE(p.max == 100);
  REQUIRE(percentiles({}).max == 0);
}
