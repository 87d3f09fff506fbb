// iaknn drive: the closed loop. The scenario's egos are driven by a planner
// that acts on a predictor's futures of their neighbours; one episode per
// model on the same seed, scored on safety and comfort (docs/closed-loop.md).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "apps/commands.h"
#include "apps/common.h"
#include "core/error.h"
#include "eval/drive.h"
#include "eval/drive_report.h"
#include "predictor/runtime.h"
#include "sim/network.h"
#include "sim/scenario.h"
#include "sim/sensor.h"

namespace iaknn::apps {
namespace {

struct DriveArgs {
  std::string scenario, out, planner, sensor, backend = "libsumo", traci;
  std::vector<std::string> models, sensor_set;
  double duration_s = -1.0, warmup_s = -1.0, noise_scale = -1.0;
  double ego_interval_s = -1.0, ego_first_s = -1.0;
  long long seed = -1;
  int egos = -1, threads = 1;
  bool quiet = false, yes = false;
  bool video = false;
  int video_ego = 0, width_px = 1280, height_px = 720;
};

int runDrive(const DriveArgs& a) {
  sim::Scenario sc = sim::loadScenario(sim::resolveScenarioPath(a.scenario));
  if (a.duration_s > 0) sc.duration_s = a.duration_s;
  if (a.warmup_s >= 0) sc.warmup_s = a.warmup_s;
  if (a.seed >= 0) sc.seed = static_cast<std::uint64_t>(a.seed);
  if (a.egos > 0) sc.ego.count = a.egos;
  if (a.ego_interval_s > 0) sc.ego.interval_s = a.ego_interval_s;
  if (a.ego_first_s >= 0) sc.ego.first_depart_s = a.ego_first_s;
  // A preset without an ego section: the defaults, on the network's first route.
  if (sc.ego.route.empty()) sc.ego.route = sim::network(sc.network).routes.at(0).id;
  if (sc.ego.count <= 0) {
    throw InputError(sc.source.string() + ": has no 'ego' section; drive needs one, or --egos N "
                                          "(docs/closed-loop.md)");
  }
  sim::checkEgoTimes(sc);
  const std::string planner = a.planner.empty() ? sc.ego.planner : a.planner;
  confirmCost("scenario '" + sc.name + "'", sim::runCost(sc), a.yes);
  eval::DriveOptions o;
  o.sensor_profile = a.sensor.empty() ? sc.sensor.profile : a.sensor;
  o.noise_scale = a.noise_scale >= 0 ? a.noise_scale : sc.sensor.noise_scale;
  if (a.sensor.empty()) o.sensor_overrides = sc.sensor.overrides;
  for (const auto& s : a.sensor_set) o.sensor_overrides.push_back(sim::parseSensorSetting(s, "--sensor-set"));
  const sim::SensorSpec spec{o.sensor_profile, o.noise_scale, o.sensor_overrides};
  spec.params();
  o.sim = simulationOptions(a.backend, a.traci);
  o.progress = !a.quiet;
  o.video_ego = a.video_ego;
  o.render.width_px = a.width_px;
  o.render.height_px = a.height_px;
  if (a.video && a.video_ego >= sc.ego.count) {
    throw InputError("--video-ego " + std::to_string(a.video_ego) + ": the scenario has " +
                     std::to_string(sc.ego.count) + " egos (0 to " +
                     std::to_string(sc.ego.count - 1) + ")");
  }
  predictor::setThreads(a.threads);
  // `sumo` as a model is the reference episode: SUMO drives the egos.
  std::vector<std::string> specs;
  bool reference = false;
  for (const auto& m : a.models) {
    if (m == "sumo") {
      reference = true;
    } else {
      specs.push_back(m);
    }
  }
  if (specs.empty() && !reference && planner != "sumo") {
    throw InputError("planner '" + planner + "' needs a predictor: --model MODEL (or --model sumo)");
  }
  auto models = loadModels(specs);
  const std::filesystem::path out = makeOutputDir(a.out);
  std::vector<eval::DriveEpisode> eps;
  if (reference || specs.empty()) {
    eval::DriveOptions r = o;
    r.planner = "sumo";
    r.sim.work_dir = out / "sumo";
    if (a.video) r.video_path = out / "video-sumo.mp4";
    eps.push_back(eval::runDriveEpisode(sc, nullptr, "sumo", r));
  }
  for (auto& m : models) {
    eval::DriveOptions r = o;
    r.planner = planner;
    r.sim.work_dir = out / ("episode-" + std::to_string(eps.size()));
    if (a.video) r.video_path = out / ("video-" + m->name() + ".mp4");
    eps.push_back(eval::runDriveEpisode(sc, m.get(), m->name(), r));
  }
  const std::string md =
      eval::writeDriveReport(out, sc, o.sensor_profile, o.noise_scale, spec.label(), a.models, eps);
  if (!a.quiet) std::fputs(md.c_str(), stdout);
  std::printf("report: %s (drive.json, drive.png)\n", (out / "drive.md").c_str());
  for (const auto& ep : eps) {
    if (!ep.video_path.empty()) {
      std::printf("video: %s (%lld frames, ego %d)\n", ep.video_path.c_str(),
                  static_cast<long long>(ep.video_frames), a.video_ego);
    }
  }
  return kExitOk;
}

}  // namespace

Command addDriveCommand(CLI::App& app) {
  auto a = std::make_shared<DriveArgs>();
  CLI::App* cmd = app.add_subcommand(
      "drive", "Closed loop: predictions drive the scenario's egos; scored on safety");
  cmd->add_option("--scenario", a->scenario, "Scenario with an ego: section (file or preset)")
      ->required();
  cmd->add_option("--model", a->models,
                  "Predictor the planner acts on (as for run; NAME=MODEL names it); `sumo` adds "
                  "the reference episode where SUMO drives the egos; repeatable: one episode each");
  cmd->add_option("--planner", a->planner,
                  "predictive-acc, predictive-lc or sumo (overrides ego.planner)")
      ->check(CLI::IsMember(sim::plannerNames()));
  cmd->add_option("--out", a->out, "Output directory")->required();
  cmd->add_option("--egos", a->egos, "Number of egos (overrides ego.count)")->check(CLI::Range(1, 1000));
  cmd->add_option("--ego-interval", a->ego_interval_s, "Seconds between egos (overrides ego.interval_s)")
      ->check(CLI::Range(0.01, 3600.0));
  cmd->add_option("--ego-first", a->ego_first_s,
                  "Seconds after the warm-up when the first ego departs (overrides ego.first_depart_s)")
      ->check(CLI::Range(0.0, 86400.0));
  cmd->add_option("--duration", a->duration_s, "Seconds after warm-up")->check(CLI::PositiveNumber);
  cmd->add_option("--warmup", a->warmup_s, "Warm-up seconds")->check(CLI::Range(0.0, 3600.0));
  cmd->add_option("--seed", a->seed, "Seed (overrides the file)")->check(CLI::Range(0LL, 4294967295LL));
  cmd->add_option("--sensor", a->sensor, "Sensor profile")->check(CLI::IsMember(sim::sensorProfiles()));
  cmd->add_option("--noise-scale", a->noise_scale, "Multiplies every sensor sigma")
      ->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--sensor-set", a->sensor_set, "FIELD=VALUE: one sensor parameter (repeatable)");
  cmd->add_option("--backend", a->backend, "libsumo or traci")->check(CLI::IsMember({"libsumo", "traci"}));
  cmd->add_option("--traci-connect", a->traci, "HOST:PORT of a SUMO server");
  cmd->add_option("--threads", a->threads, "Torch threads (0 = all cores)")->check(CLI::Range(0, 256));
  cmd->add_flag("--video", a->video,
                "Per episode, a video following one ego (DIR/video-MODEL.mp4): the ego in "
                "magenta, its planned path, the predictions it acted on");
  cmd->add_option("--video-ego", a->video_ego, "Which ego the video follows (0 = the first)")
      ->check(CLI::Range(0, 999));
  cmd->add_option("--width", a->width_px, "Video width in pixels")->check(CLI::Range(320, 3840));
  cmd->add_option("--height", a->height_px, "Video height in pixels")->check(CLI::Range(240, 2160));
  cmd->add_flag("--quiet", a->quiet, "Print only the summary line");
  cmd->add_flag("--yes", a->yes, "Run even when the scenario simulates more than 3 h");
  return {cmd, [a] { return runDrive(*a); }};
}

}  // namespace iaknn::apps
