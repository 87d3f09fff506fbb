// iaknn render: re-render a finished run's video (or one frame) from its
// predictions.h5, without simulating again.
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <map>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/error.h"
#include "core/progress.h"
#include "eval/frame_builder.h"
#include "eval/metrics.h"
#include "eval/prediction_log.h"
#include "eval/renderer.h"
#include "sim/network.h"
#include "sim/sensor.h"

namespace iaknn::apps {
namespace {

struct RenderArgs {
  std::string run;
  std::string out;
  long long follow_id = -1;
  double from_s = -1, to_s = -1, snapshot_s = -1;
  std::string view = "fixed";
  int width_px = 1280, height_px = 720;
  double fps = 10.0;
};

// The logged vehicles and observed points of one step into the frame builder.
void beginStep(const eval::PredictionLog& log, std::int64_t step, eval::FrameBuilder& frames) {
  std::vector<eval::RenderVehicle> vs;
  if (const auto it = log.truth.find(step); it != log.truth.end()) {
    for (const auto& r : it->second) {
      vs.push_back({r.id, r.cx_m, r.cy_m, r.heading_rad, r.length_m, r.width_m,
                    static_cast<VehicleClass>(r.vclass & 15), (r.vclass & 16) != 0});
    }
  }
  std::vector<eval::ObservedPoint> obs;
  if (const auto it = log.observed.find(step); it != log.observed.end()) {
    for (const auto& r : it->second) obs.push_back({r.id, r.cx_m, r.cy_m});
  }
  frames.beginStep(step, step * log.header.dt_s, std::move(vs), obs);
}

// The running host RMSE shown in the frames: the host points whose truth
// arrives at this step, as the online scorer saw them.
void scoreArrivals(const std::multimap<std::int64_t, const eval::ScoredWindow*>& by_frame,
                   std::int64_t step, int L, std::vector<eval::MetricsAccumulator>& running) {
  for (auto it = by_frame.lower_bound(step - L); it != by_frame.end() && it->first < step; ++it) {
    const eval::ScoredWindow& w = *it->second;
    // Host = agent 0; a host-only log stores one agent per window.
    const std::size_t pi = static_cast<std::size_t>(step - w.frame - 1) * w.agent_ids.size();
    if (!w.truth_mask[pi]) continue;
    for (std::size_t m = 0; m < running.size(); ++m) {
      running[m].addPoint(static_cast<int>(step - w.frame - 1), true,
                          w.mean[m][pi * 2] - w.truth[pi * 2],
                          w.mean[m][pi * 2 + 1] - w.truth[pi * 2 + 1], nullptr);
    }
  }
}

// The camera of `render`: the command line's view and size over the
// recorded study area (the log keeps a 150 m margin around it).
eval::RenderOptions renderOptions(const RenderArgs& a, const eval::PredictionLogHeader& h) {
  eval::RenderOptions ro;
  ro.width_px = a.width_px;
  ro.height_px = a.height_px;
  ro.fps = a.fps;
  ro.view = a.view == "follow" ? eval::RenderView::kFollow
            : a.view == "map"  ? eval::RenderView::kMap
                               : eval::RenderView::kFixed;
  if (ro.view == eval::RenderView::kMap) {
    try {
      ro.road_frame = sim::network(h.network).frame;
    } catch (const InputError& e) {
      throw InputError("--view map: the run's network '" + h.network +
                       "' is needed to lay the road as it lies: " + e.what());
    }
  }
  ro.view_start_m = h.view_start_m + 150.0;  // the study area (the log keeps a 150 m margin)
  ro.view_end_m = h.view_end_m - 150.0;
  return ro;
}

// What the frames show and where the automatic focus may be.
eval::FrameBuilderOptions frameOptions(const RenderArgs& a, const eval::PredictionLogHeader& h,
                                       const eval::RenderOptions& ro) {
  eval::FrameBuilderOptions fo;
  fo.models = h.models;
  fo.scenario = h.scenario;
  fo.sensor = sim::SensorSpec{h.sensor_profile, h.noise_scale, h.sensor_overrides}.label();
  fo.history_frames = h.history_frames;
  fo.horizon_frames = h.horizon_frames;
  fo.follow_id = a.follow_id;
  if (ro.view != eval::RenderView::kFollow) {
    fo.view_start_m = ro.view_start_m;
    fo.view_end_m = ro.view_end_m;
  }
  return fo;
}

int runRender(const RenderArgs& a) {
  const std::filesystem::path dir(a.run);
  const eval::PredictionLog log = eval::readPredictionLog(dir / "predictions.h5");
  const auto& h = log.header;
  if (log.truth.empty())
    throw InputError("'" + (dir / "predictions.h5").string() + "' holds no frames to render");
  if (log.lanes.lanes.empty())
    throw InputError("'" + (dir / "predictions.h5").string() + "' holds no lane geometry");
  const double dt = h.dt_s;
  const std::int64_t first = log.truth.begin()->first, last = log.truth.rbegin()->first;
  const std::int64_t from = a.from_s >= 0 ? std::llround(a.from_s / dt) : first + h.history_frames;
  const std::int64_t to =
      a.to_s >= 0 ? std::min<std::int64_t>(last, std::llround(a.to_s / dt)) : last;
  const std::int64_t snapshot = a.snapshot_s >= 0 ? std::llround(a.snapshot_s / dt) : -1;
  if (snapshot >= 0 && (snapshot < first || snapshot > last)) {
    throw InputError("--snapshot: " + std::to_string(a.snapshot_s) +
                     " s is outside the recorded frames (" + std::to_string(first * dt) + " to " +
                     std::to_string(last * dt) + " s)");
  }
  if (snapshot < 0 && from > to) throw InputError("--from/--to: empty time range");

  const eval::RenderOptions ro = renderOptions(a, h);
  eval::Renderer renderer(log.lanes, ro);
  const eval::FrameBuilderOptions fo = frameOptions(a, h, ro);
  eval::FrameBuilder frames(fo);

  std::filesystem::path video_path;
  std::unique_ptr<eval::VideoWriter> writer;
  if (snapshot < 0) {
    video_path = a.out.empty() ? dir / "video.mp4" : std::filesystem::path(a.out);
    writer = std::make_unique<eval::VideoWriter>(video_path, ro.fps, ro.width_px, ro.height_px);
    if (writer->fallbackUsed()) {
      spdlog::warn("H.264 (avc1) is not available in this OpenCV build; writing MJPG to {}",
                   writer->path().string());
    }
  }
  // Windows by prediction step, in the order the run made them.
  std::multimap<std::int64_t, const eval::ScoredWindow*> by_frame;
  for (const auto& w : log.windows) by_frame.emplace(w.frame, &w);
  std::vector<eval::MetricsAccumulator> running(h.models.size(),
                                                eval::MetricsAccumulator(h.horizon_frames, dt));
  const std::int64_t stride = std::max<std::int64_t>(1, std::llround(1.0 / (ro.fps * dt)));
  const int L = h.horizon_frames;
  Progress progress("render", static_cast<double>(to - first + 1), "steps");
  for (std::int64_t step = first; step <= std::max(to, snapshot); ++step) {
    beginStep(log, step, frames);
    scoreArrivals(by_frame, step, L, running);
    const auto [b, e] = by_frame.equal_range(step);
    for (auto it = b; it != e; ++it) frames.addPrediction(*it->second);
    std::vector<eval::ModelRmse> rmse;
    for (std::size_t m = 0; m < h.models.size(); ++m)
      rmse.push_back({h.models[m], running[m].rmseOverall(true)});
    frames.setRmse(std::move(rmse));
    if (writer && step >= from && step <= to && (step - from) % stride == 0) {
      writer->write(renderer.render(frames.frame()));
    }
    if (step == snapshot) {
      char name[64];
      std::snprintf(name, sizeof name, "snapshot-%.1fs.png", step * dt);
      const std::filesystem::path png = a.out.empty() ? dir / name : std::filesystem::path(a.out);
      renderer.writePng(frames.frame(), png);
      if (frames.focusId() >= 0) {
        std::printf("wrote %s (t = %.1f s, focus vehicle %lld, inside the view)\n", png.c_str(),
                    step * dt, static_cast<long long>(frames.focusId()));
      } else {
        std::printf(
            "wrote %s (t = %.1f s, no focus: no host predicted so far is inside the view "
            "at this time)\n",
            png.c_str(), step * dt);
      }
    }
    progress.update(static_cast<double>(step - first + 1));
  }
  progress.finish();
  if (writer) {
    writer->close();
    std::printf("wrote %s: %lld frames at %.0f fps, %dx%d, %s\n", writer->path().c_str(),
                static_cast<long long>(writer->frames()), ro.fps, ro.width_px, ro.height_px,
                writer->fallbackUsed() ? "MJPG (fallback: H.264 unavailable)" : "H.264");
  }
  return kExitOk;
}

}  // namespace

Command addRenderCommand(CLI::App& app) {
  auto a = std::make_shared<RenderArgs>();
  CLI::App* cmd = app.add_subcommand(
      "render", "Re-render a finished run's video or one frame from its predictions.h5");
  cmd->add_option("--run", a->run, "Output directory of `iaknn run`")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--out", a->out,
                  "Video file (.mp4) or, with --snapshot, PNG (default: in the run directory)");
  cmd->add_option("--follow", a->follow_id, "Vehicle id to follow and highlight")
      ->check(CLI::Range(0LL, 1LL << 40));
  cmd->add_option("--view", a->view,
                  "fixed (study area, straightened), follow (a host) or map (the road as it lies "
                  "in SUMO's coordinates)")
      ->check(CLI::IsMember({"fixed", "follow", "map"}));
  cmd->add_option("--from", a->from_s, "Start, simulated seconds")->check(CLI::NonNegativeNumber);
  cmd->add_option("--to", a->to_s, "End, simulated seconds")->check(CLI::NonNegativeNumber);
  cmd->add_option("--snapshot", a->snapshot_s,
                  "Write one PNG at this simulated time instead of a video")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--width", a->width_px, "Width in pixels")->check(CLI::Range(320, 7680));
  cmd->add_option("--height", a->height_px, "Height in pixels")->check(CLI::Range(240, 4320));
  cmd->add_option("--fps", a->fps, "Frames per simulated second")->check(CLI::Range(1.0, 10.0));
  return {cmd, [a] { return runRender(*a); }};
}

}  // namespace iaknn::apps
