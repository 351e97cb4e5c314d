#include "filters/pipeline.hpp"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <limits>
#include <mutex>
#include <optional>
#include <semaphore>
#include <thread>

#include <oneapi/tbb/flow_graph.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/task_arena.h>

#include "math/least_squares.hpp"

namespace persona {
namespace {

namespace flow = oneapi::tbb::flow;

double ms_since(FrameClock::time_point t0) {
  return std::chrono::duration<double, std::milli>(FrameClock::now() - t0).count();
}

// Live sources: the capture thread leaves its newest frame here; taking it empties the
// slot, and a frame replaced before it was taken is dropped.
class NewestFrame {
 public:
  /// Returns true when it replaced (dropped) a frame nobody took.
  bool put(RecordPtr r) {
    std::lock_guard lock(mutex_);
    const bool dropped = slot_ != nullptr;
    slot_ = std::move(r);
    ready_.notify_one();
    return dropped;
  }
  /// The newest frame; nullptr once closed (a frame left in the slot is then returned
  /// by `leftover`).
  RecordPtr take() {
    std::unique_lock lock(mutex_);
    ready_.wait(lock, [&] { return slot_ || closed_; });
    if (closed_) return nullptr;
    return std::move(slot_);
  }
  void close() {
    std::lock_guard lock(mutex_);
    closed_ = true;
    ready_.notify_all();
  }
  bool leftover() {
    std::lock_guard lock(mutex_);
    return slot_ != nullptr;
  }

 private:
  std::mutex mutex_;
  std::condition_variable ready_;
  RecordPtr slot_;
  bool closed_ = false;
};

// The first error of a run, by frame: later ones are consequences of it. Frames before the
// failing one are still processed and written; it and those after it are not.
class FirstError {
 public:
  /// `frame`: the frame it came with (the source's error comes with none: it stops nothing
  /// already pulled).
  void set(std::exception_ptr e, std::int64_t frame = std::numeric_limits<std::int64_t>::max()) {
    std::lock_guard lock(mutex_);
    if (!error_ || frame < first_) error_ = e, first_ = frame;
    failed_ = true;
  }
  bool failed() const { return failed_; }
  /// Whether a frame comes at or after the failing one.
  bool stops(std::int64_t frame) const { return frame >= first_.load(); }
  void rethrow() {
    std::lock_guard lock(mutex_);
    if (error_) std::rethrow_exception(error_);
  }

 private:
  std::mutex mutex_;
  std::exception_ptr error_;
  std::atomic<std::int64_t> first_{std::numeric_limits<std::int64_t>::max()};
  std::atomic<bool> failed_{false};
};

}  // namespace

Pipeline::Pipeline(std::vector<std::unique_ptr<Stage>> stages, PipelineSettings settings)
    : stages_(std::move(stages)), settings_(std::move(settings)) {
  assert(settings_.max_in_flight >= 1);
}

FrameFormat Pipeline::configure(const FrameFormat& input) {
  FrameFormat f = input;
  for (auto& s : stages_) f = s->configure(f);
  configured_ = true;
  return f;
}

const RunStats& Pipeline::run(const FrameSource& source, const FrameSink& sink,
                              const std::function<bool()>& stop, const ProgressFn& progress) {
  assert(configured_);
  const std::size_t n_stages = stages_.size();
  // Timing slots: source, each stage, sink.
  std::vector<std::vector<double>> stage_ms(n_stages + 2);
  std::vector<double> latency_ms, roughness, driver_gap, puppet_gap;
  stats_ = RunStats{};
  FirstError error;         // of a stage or the sink: the frames before it are still written
  FirstError source_error;  // of the source: the frames before it still are
  std::atomic<std::int64_t> frames_in{0}, dropped{0};
  std::counting_semaphore<> tokens(settings_.max_in_flight);
  const auto t_start = FrameClock::now();

  // The feeder blocks on tokens outside the graph, so the graph gets an arena of its own
  // with a worker for every core: the calling thread's implicit arena keeps a slot for the
  // caller, which never takes it, and left the graph one worker, every frame through every
  // stage in turn (38 fps on 640x480 with 2 cores; 61 with two frames at once). The arena
  // keeps one more slot, for the caller's own calls into it (making the graph, waiting for
  // it at the end), so that they run on the caller rather than being handed to a worker.
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  oneapi::tbb::global_control workers(oneapi::tbb::global_control::max_allowed_parallelism,
                                      cores + 1);
  oneapi::tbb::task_arena arena(cores + 1, 1);
  std::optional<flow::graph> graph;
  arena.execute([&] { graph.emplace(); });  // a graph spawns its tasks where it was made
  flow::graph& g = *graph;
  using Node = flow::function_node<RecordPtr, RecordPtr>;
  using Sequencer = flow::sequencer_node<RecordPtr>;
  std::vector<std::unique_ptr<flow::graph_node>> nodes;
  flow::receiver<RecordPtr>* entry = nullptr;
  flow::sender<RecordPtr>* tail = nullptr;
  const auto link = [&](flow::receiver<RecordPtr>& r, flow::sender<RecordPtr>* s) {
    if (s)
      flow::make_edge(*s, r);
    else
      entry = &r;
  };
  const auto add_sequencer = [&] {
    auto seq = std::make_unique<Sequencer>(
        g, [](const RecordPtr& r) { return static_cast<std::size_t>(r->index); });
    link(*seq, tail);
    tail = seq.get();
    nodes.push_back(std::move(seq));
  };

  // Source order is restored before every serial stage but the first (the feeder puts
  // frames in order) and before the sink: not only a parallel stage reorders frames, a
  // serial node hands its next frame to another worker before it passes on the last one,
  // so two frames can overtake between serial nodes.
  for (std::size_t i = 0; i < n_stages; ++i) {
    Stage& stage = *stages_[i];
    if (stage.serial() && tail) add_sequencer();
    auto node = std::make_unique<Node>(
        g, stage.serial() ? flow::serial : flow::unlimited, [&stage, i, &error](RecordPtr r) {
          if (error.stops(r->index)) return r;  // draining after an error: passed on untouched
          const auto t0 = FrameClock::now();
          try {
            stage.process(*r);
          } catch (...) {
            error.set(std::current_exception(), r->index);
          }
          r->stage_ms[i + 1] = ms_since(t0);
          return r;
        });
    link(*node, tail);
    tail = node.get();
    nodes.push_back(std::move(node));
  }
  if (tail) add_sequencer();

  flow::function_node<RecordPtr, flow::continue_msg> sink_node(
      g, flow::serial, [&](const RecordPtr& r) {
        if (!error.stops(r->index)) {
          const auto t0 = FrameClock::now();
          try {
            sink(*r);
            r->stage_ms[n_stages + 1] = ms_since(t0);
            latency_ms.push_back(ms_since(r->arrival));
            if (!std::isnan(r->roughness)) roughness.push_back(r->roughness);
            if (!std::isnan(r->mouth_gaps[0])) {
              driver_gap.push_back(r->mouth_gaps[0]);
              puppet_gap.push_back(r->mouth_gaps[1]);
            }
            for (std::size_t s = 0; s < stage_ms.size(); ++s) stage_ms[s].push_back(r->stage_ms[s]);
            ++stats_.frames_out;
          } catch (...) {
            error.set(std::current_exception(), r->index);
          }
        }
        if (progress) {
          stats_.frames_in = frames_in;
          stats_.frames_dropped = dropped;
          stats_.seconds = ms_since(t_start) / 1000.0;
          stats_.fps = stats_.seconds > 0 ? stats_.frames_out / stats_.seconds : 0;
          progress(stats_);
        }
        tokens.release();
        return flow::continue_msg();
      });
  link(sink_node, tail);

  const auto make_record = [&] {
    auto r = std::make_shared<FrameRecord>();
    r->stage_ms.assign(n_stages + 2, 0.0);
    return r;
  };
  // Pulls one frame into `r`, timing it as the source stage; false at the end or on error.
  // A live source's time is mostly waiting for the device: not a cost, not recorded.
  const bool timed_source = settings_.policy == SourcePolicy::file;
  const auto pull = [&](FrameRecord& r) {
    const auto t0 = FrameClock::now();
    try {
      if (!source(r)) return false;
    } catch (...) {
      source_error.set(std::current_exception());
      return false;
    }
    if (timed_source) r.stage_ms[0] = ms_since(t0);
    ++frames_in;
    return true;
  };

  std::int64_t index = 0;
  if (settings_.policy == SourcePolicy::file) {
    for (;;) {
      tokens.acquire();
      if (stop() || error.failed()) break;
      RecordPtr r = make_record();
      if (!pull(*r)) break;
      r->index = index++;
      entry->try_put(r);
    }
  } else {
    NewestFrame newest;
    std::thread capture([&] {
      while (!stop() && !error.failed()) {
        RecordPtr r = make_record();
        if (!pull(*r)) break;
        if (newest.put(std::move(r))) ++dropped;
      }
      newest.close();
    });
    for (;;) {
      tokens.acquire();
      RecordPtr r = newest.take();
      if (!r) break;
      r->index = index++;
      entry->try_put(r);
    }
    capture.join();
    // A frame captured after the graph stopped taking them never entered it.
    if (newest.leftover()) ++dropped;
  }
  g.wait_for_all();

  stats_.frames_in = frames_in;
  stats_.frames_dropped = dropped;
  stats_.seconds = ms_since(t_start) / 1000.0;
  stats_.fps = stats_.seconds > 0 ? stats_.frames_out / stats_.seconds : 0;
  stats_.latency_ms = percentiles(latency_ms);
  if (!roughness.empty()) stats_.roughness = percentiles(roughness).p50;
  // As eval's mouth_gain, whose still threshold (eval.still_std) it keeps.
  constexpr double kStillGap = 0.002;
  stats_.mouth_gain = least_squares_slope(driver_gap, puppet_gap, kStillGap);
  if (timed_source) stats_.stages.push_back({settings_.source_name, percentiles(stage_ms[0])});
  for (std::size_t i = 0; i < n_stages; ++i)
    stats_.stages.push_back({stages_[i]->name(), percentiles(stage_ms[i + 1])});
  stats_.stages.push_back({settings_.sink_name, percentiles(stage_ms[n_stages + 1])});
  error.rethrow();
  source_error.rethrow();
  return stats_;
}

}  // namespace persona
