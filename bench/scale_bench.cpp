// Scale benchmark (timed harness runs, not a unit test): how the cost grows
// with the work, part by part, and the fitted exponent k of cost ∝ work^k
// (least squares on the logs; k <= 1.1 is linear). Every figure is the
// median of --repeats runs; each run is a child `iaknn` process, so its peak
// RSS is its own (/usr/bin/time's %M).
//   toroad    RoadFrame::toRoad per point on winding paths of 500 .. 50,000
//             points, the grid against the scan of every segment;
//   vehicles  `run` with IaKNN + CV on a corridor from scripts/make-corridor.py
//             whose study area is the corridor (every vehicle a host, every
//             1 s): cost per recorded step, steps/s, windows/s, peak RSS
//             against the vehicles predicted per step;
//   duration  `run` of us101-moderate with IaKNN + CV, --record host, for
//             5 min, 30 min, 2 h: real-time factor, peak RSS, output bytes;
//   cells     `suite --merge` of 10 .. 10,000 shards of one small cell
//             (copies of one real cell under distinct keys): time, peak RSS;
//   dataset   `evaluate` (CV) and `train` (IaKNN, one epoch of 20,000
//             windows) on .h5 splits of 0.5, 2 and 8 GB, built by repeating
//             the windows of a real NGSIM slice: windows/s, peak RSS.
// Usage: scale_bench [--parts toroad,vehicles,duration,cells,dataset]
//                    [--repeats N] [--work DIR] [--quick]
//   --quick: smaller sizes throughout (a first look in minutes).
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "bench/spread.h"
#include "core/build_config.h"
#include "core/dataset.h"
#include "sim/road_frame.h"

extern char** environ;

using namespace iaknn;
using bench::Spread;
namespace fs = std::filesystem;

namespace {

struct Child {
  double wall_s = 0, rss_mb = 0;
};

// Runs argv (stdout and stderr to `log`) under /usr/bin/time, which reports
// the child's own peak RSS: a child spawned from this process would count
// this process's pages too (Linux carries the parent's high-water mark
// through fork and exec). Exits the bench if it fails.
Child runChild(const std::vector<std::string>& argv_in, const fs::path& log) {
  const fs::path rss_file = log.string() + ".rss";
  std::vector<std::string> argv = {"/usr/bin/time", "-f", "%M", "-o", rss_file.string()};
  argv.insert(argv.end(), argv_in.begin(), argv_in.end());
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  pid_t pid = 0;
  if (posix_spawn(&pid, args[0], &fa, nullptr, args.data(), environ) != 0) {
    std::fprintf(stderr, "cannot start %s (Debian package 'time')\n", args[0]);
    std::exit(1);
  }
  posix_spawn_file_actions_destroy(&fa);
  int status = 0;
  waitpid(pid, &status, 0);
  Child c;
  c.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::string cmd;
    for (const auto& a : argv_in) cmd += a + " ";
    std::fprintf(stderr, "failed (see %s): %s\n", log.c_str(), cmd.c_str());
    std::exit(1);
  }
  std::ifstream rss(rss_file);
  double kb = 0;
  rss >> kb;
  c.rss_mb = kb / 1024.0;
  return c;
}

nlohmann::json readJson(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

std::uintmax_t treeBytes(const fs::path& dir) {
  std::uintmax_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) n += e.file_size();
  return n;
}

// Exponent k of y = c x^k, least squares on the logs.
double exponent(const std::vector<double>& x, const std::vector<double>& y) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double n = static_cast<double>(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double lx = std::log(x[i]), ly = std::log(y[i]);
    sx += lx;
    sy += ly;
    sxx += lx * lx;
    sxy += lx * ly;
  }
  const double d = n * sxx - sx * sx;
  return d > 0 ? (n * sxy - sx * sy) / d : 0.0;
}

void printExponent(const char* what, const std::vector<double>& x, const std::vector<double>& y,
                   double goal) {
  const double k = exponent(x, y);
  std::printf("  exponent %-34s k = %5.2f  (goal <= %.1f: %s)\n", what, k, goal,
              k <= goal ? "met" : "MISSED");
}

struct Bench {
  std::string iaknn, source;
  fs::path work;
  int repeats = 3;
  bool quick = false;

  // ---- toRoad -----------------------------------------------------------
  void toroad() {
    std::printf("\ntoroad: ns per RoadFrame::toRoad call, points within 25 m of the road\n");
    std::printf("  %10s %12s %12s\n", "path pts", "grid ns", "scan ns");
    std::vector<double> n_pts, grid_ns, scan_ns;
    for (const int n : quick ? std::vector<int>{500, 5000} : std::vector<int>{500, 5000, 50000}) {
      std::vector<sim::Point2> line;
      double x = 0, y = 0, h = 0;
      for (int i = 0; i < n; ++i) {
        line.push_back({x, y});
        h += 2.0 / 300.0 * std::sin(i / 400.0);
        x += 2.0 * std::cos(h);
        y += 2.0 * std::sin(h);
      }
      const sim::RoadFrame f(line, 0.0);
      std::mt19937_64 rng(1);
      std::uniform_int_distribution<std::size_t> v(0, line.size() - 1);
      std::uniform_real_distribution<double> off(-25, 25);
      std::vector<sim::Point2> q(20000);
      for (auto& p : q) {
        const auto& a = line[v(rng)];
        p = {a.x_m + off(rng), a.y_m + off(rng)};
      }
      const auto time = [&](bool scan, int points) {
        Spread s;
        for (int r = 0; r < repeats; ++r) {
          double sink = 0;
          const auto t0 = std::chrono::steady_clock::now();
          for (int i = 0; i < points; ++i) {
            const auto& p = q[static_cast<std::size_t>(i) % q.size()];
            sink += (scan ? f.toRoadByScan(p.x_m, p.y_m) : f.toRoad(p.x_m, p.y_m)).x_m;
          }
          const double dt =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          s.v.push_back(dt / points * 1e9 + (sink == 0.12345 ? 1 : 0));
        }
        return s.median();
      };
      n_pts.push_back(n);
      grid_ns.push_back(time(false, 200000));
      scan_ns.push_back(time(true, std::max(2000, 20000000 / n)));
      std::printf("  %10d %12.0f %12.0f\n", n, grid_ns.back(), scan_ns.back());
    }
    printExponent("grid ns ~ path points", n_pts, grid_ns, 0.2);
    std::printf("  (the scan's exponent, for comparison: %.2f)\n", exponent(n_pts, scan_ns));
  }

  // ---- vehicles ---------------------------------------------------------
  void vehicles() {
    std::printf(
        "\nvehicles: run, IaKNN + CV every 1 s on every vehicle of a corridor "
        "(5 lanes, 9,500 veh/h in)\n");
    std::printf("  %8s %9s %10s %10s %11s %9s\n", "km", "vehicles", "ms/step", "steps/s",
                "windows/s", "RSS MB");
    std::vector<double> veh, cost;
    // 9,500 veh/h into five lanes runs at about 119 vehicles per km
    // (measured on 2 and 6 km), so the corridor's length sets the count.
    const std::vector<double> targets =
        quick ? std::vector<double>{200, 600} : std::vector<double>{500, 1000, 2500, 5000};
    for (const double target : targets) {
      const double L = std::round((target / 119.0 + 0.2) * 10.0) / 10.0;
      const fs::path net = work / ("corridor-" + std::to_string(static_cast<int>(L * 10)));
      runChild({"python3", source + "/scripts/make-corridor.py", "--length-km", std::to_string(L),
                "--out", net.string()},
               work / "corridor.log");
      // Warm-up: the time the first vehicles need to cross the corridor.
      const double warmup = std::ceil(L * 1000.0 / 22.0 / 10.0) * 10.0 + 60.0;
      const fs::path yaml =
          work / ("corridor-" + std::to_string(static_cast<int>(L * 10)) + ".yaml");
      std::ofstream(yaml) << corridorScenario(net, warmup, 30);
      Spread ms, steps, windows, rss, hosts;
      for (int r = 0; r < repeats; ++r) {
        const fs::path out = work / "vehicles-run";
        fs::remove_all(out);
        const Child c =
            runChild({iaknn, "run", "--scenario", yaml.string(), "--model", "iaknn", "--model",
                      "cv", "--record", "metrics", "--quiet", "--yes", "--out", out.string()},
                     work / "vehicles.log");
        const auto j = readJson(out / "run.json");
        const double recorded_s =
            j["times"]["total_s"].get<double>() - j["times"]["warmup_done_s"].get<double>();
        const double recorded_steps = 30 / 0.1;
        ms.v.push_back(recorded_s / recorded_steps * 1e3);
        steps.v.push_back(recorded_steps / recorded_s);
        windows.v.push_back(j["counts"]["windows"].get<double>() / recorded_s);
        hosts.v.push_back(j["counts"]["windows"].get<double>() /
                          std::max(1.0, j["counts"]["prediction_times"].get<double>()));
        rss.v.push_back(c.rss_mb);
      }
      veh.push_back(hosts.median());
      cost.push_back(ms.median());
      std::printf("  %8.1f %9.0f %10.1f %10.1f %11.0f %9.0f\n", L, hosts.median(), ms.median(),
                  steps.median(), windows.median(), rss.median());
    }
    printExponent("ms per recorded step ~ vehicles", veh, cost, 1.1);
  }

  std::string corridorScenario(const fs::path& net, double warmup, double duration) const {
    std::ostringstream y;
    y << "name: corridor\ndescription: scale benchmark corridor\nnetwork: " << net.string()
      << "\nseed: 7\nduration_s: " << duration << "\nwarmup_s: " << warmup
      << "\nstep_length_s: 0.1\n"
         "demand: {mainline_vph: 9500, onramp_vph: 0, offramp_share: 0}\n"
         "vehicle_mix:\n"
         "  car: {share: 0.96, length_m: {mean: 4.7, std: 0.4, min: 3.8, max: 6.0}, width_m: "
         "{mean: 1.85, std: 0.1, min: 1.6, max: 2.1}}\n"
         "  truck: {share: 0.04, length_m: {mean: 13.5, std: 2.5, min: 9.0, max: 18.0}, width_m: "
         "{mean: 2.5, std: 0.05, min: 2.4, max: 2.6}, max_speed_mps: 25}\n"
         "drivers:\n  types_per_class: 8\n"
         "  speed_factor: {mean: 1.0, std: 0.1, min: 0.7, max: 1.3}\n"
         "  accel_mps2: {mean: 1.3, std: 0.2, min: 0.9, max: 1.8}\n"
         "  decel_mps2: {mean: 2.5, std: 0.4, min: 1.8, max: 3.2}\n"
         "  headway_s: {mean: 1.25, std: 0.2, min: 0.9, max: 1.6}\n"
         "  min_gap_m: {mean: 2.0, std: 0.2, min: 1.5, max: 2.5}\n"
         "  lc_keep_right: 0.0\n  lc_assertive: 1.5\n  lc_cooperative: 1.0\n"
         "  lc_speed_gain: 1.0\n  lc_overtake_right: 1.0\n  lane_change_duration_s: 3.0\n"
         "sensor: {profile: ngsim-like, noise_scale: 1.0}\n"
         "hosts: {history_s: 2.0, horizon_s: 5.0}\nprediction: {cadence_s: 1.0}\n";
    return y.str();
  }

  // ---- duration ---------------------------------------------------------
  void duration() {
    std::printf("\nduration: run us101-moderate, IaKNN + CV every 1 s, --record host\n");
    std::printf("  %10s %10s %12s %9s %12s\n", "recorded s", "wall s", "x real time", "RSS MB",
                "output MB");
    std::vector<double> dur, wall, rss;
    const std::vector<double> durations =
        quick ? std::vector<double>{120, 600} : std::vector<double>{300, 1800, 7200};
    for (const double d : durations) {
      Spread w, rt, m, bytes;
      for (int r = 0; r < repeats; ++r) {
        const fs::path out = work / "duration-run";
        fs::remove_all(out);
        const Child c =
            runChild({iaknn, "run", "--scenario", "us101-moderate", "--duration",
                      std::to_string(static_cast<int>(d)), "--model", "iaknn", "--model", "cv",
                      "--record", "host", "--quiet", "--yes", "--out", out.string()},
                     work / "duration.log");
        w.v.push_back(c.wall_s);
        rt.v.push_back(readJson(out / "run.json")["real_time_factor"].get<double>());
        m.v.push_back(c.rss_mb);
        bytes.v.push_back(treeBytes(out) / 1e6);
      }
      dur.push_back(d);
      wall.push_back(w.median());
      rss.push_back(m.median());
      std::printf("  %10.0f %10.1f %12.1f %9.0f %12.1f\n", d, w.median(), rt.median(), m.median(),
                  bytes.median());
    }
    printExponent("wall s ~ recorded s", dur, wall, 1.1);
    std::printf("  peak RSS, longest / shortest: %.2f (goal <= 1.2: %s)\n",
                rss.back() / rss.front(), rss.back() / rss.front() <= 1.2 ? "met" : "MISSED");
  }

  // ---- cells ------------------------------------------------------------
  void cells() {
    std::printf("\ncells: suite --merge of N shards, one small cell each\n");
    std::printf("  %8s %10s %9s\n", "shards", "wall s", "RSS MB");
    const fs::path base = work / "cell-base";
    fs::remove_all(base);
    const fs::path suite = work / "cell.yaml";
    std::ofstream(suite) << "name: scale-cells\ndescription: one small cell\nscenarios: [" << source
                         << "/tests/fixtures/lane1-constant.yaml]\nseeds: [1]\n"
                         << "sensor_profiles: [ngsim-like]\nnoise_scales: [1.0]\n"
                         << "models: [cv]\nduration_s: 30\nwarmup_s: 20\n";
    runChild({iaknn, "suite", "--suite", suite.string(), "--out", base.string(), "--jobs", "1"},
             work / "cells.log");
    fs::path cell;
    for (const auto& e : fs::directory_iterator(base / "cells"))
      if (e.is_directory()) cell = e.path();
    std::vector<double> n_shards, wall;
    for (const int n : quick ? std::vector<int>{10, 100} : std::vector<int>{10, 100, 1000, 10000}) {
      const fs::path shards = work / ("shards-" + std::to_string(n));
      fs::remove_all(shards);
      std::vector<std::string> argv = {iaknn, "suite", "--out", (work / "merged").string(),
                                       "--merge"};
      for (int k = 0; k < n; ++k) {
        const fs::path d = shards / std::to_string(k);
        fs::create_directories(d / "cells");
        fs::copy_file(base / "suite.name", d / "suite.name");
        fs::copy(cell, d / "cells" / (cell.filename().string() + "-" + std::to_string(k)),
                 fs::copy_options::recursive);
        argv.push_back(d.string());
      }
      Spread w, m;
      for (int r = 0; r < repeats; ++r) {
        fs::remove_all(work / "merged");
        const Child c = runChild(argv, work / "merge.log");
        w.v.push_back(c.wall_s);
        m.v.push_back(c.rss_mb);
      }
      n_shards.push_back(n);
      wall.push_back(w.median());
      std::printf("  %8d %10.2f %9.0f\n", n, w.median(), m.median());
    }
    printExponent("wall s ~ shards", n_shards, wall, 1.1);
  }

  // ---- dataset ----------------------------------------------------------
  void dataset() {
    std::printf(
        "\ndataset: evaluate (CV) and train (IaKNN, 1 epoch of 20,000 windows) by file "
        "size\n");
    std::printf("  %8s %9s %13s %9s %12s %9s\n", "GB", "windows", "eval win/s", "eval MB",
                "train win/s", "train MB");
    const fs::path seed_h5 = work / "seed.h5";
    runChild({iaknn, "ngsim-windows", "--input",
              source + "/tests/fixtures/ngsim/us101-0750am-frames1200-1799.csv", "--out",
              seed_h5.string(), "--cadence-frames", "1"},
             work / "dataset.log");
    const std::vector<SceneWindow> seed = readDataset(seed_h5);
    const double seed_bytes = static_cast<double>(fs::file_size(seed_h5)) / seed.size();
    std::vector<double> n_windows, eval_s, train_s;
    for (const double gb : quick ? std::vector<double>{0.1, 0.4} : std::vector<double>{0.5, 2, 8}) {
      const fs::path dir = work / ("data-" + std::to_string(static_cast<int>(gb * 10)));
      const auto W = static_cast<std::int64_t>(gb * 1e9 / seed_bytes);
      if (!fs::exists(dir / "train.h5")) {
        fs::create_directories(dir);
        WindowSpec spec;
        for (const char* split : {"train.h5", "val.h5"}) {
          DatasetWriter w(dir / split, spec, {{"software_version", kVersion}});
          const std::int64_t n = std::string(split) == "train.h5" ? W : 2000;
          for (std::int64_t i = 0; i < n; ++i)
            w.add(seed[static_cast<std::size_t>(i) % seed.size()]);
          w.finish();
        }
      }
      Spread ew, em, tw, tm;
      for (int r = 0; r < repeats; ++r) {
        const Child e = runChild({iaknn, "evaluate", "--data", (dir / "train.h5").string(),
                                  "--model", "cv", "--out", (work / "eval").string()},
                                 work / "evaluate.log");
        ew.v.push_back(W / e.wall_s);
        em.v.push_back(e.rss_mb);
        const Child t =
            runChild({iaknn, "train", "--model", "iaknn", "--data", dir.string(), "--epochs", "1",
                      "--max-train-windows", "20000", "--out", (work / "train.pt").string()},
                     work / "train.log");
        tw.v.push_back(20000.0 / t.wall_s);
        tm.v.push_back(t.rss_mb);
      }
      n_windows.push_back(static_cast<double>(W));
      eval_s.push_back(W / ew.median());
      train_s.push_back(20000.0 / tw.median());
      std::printf("  %8.1f %9lld %13.0f %9.0f %12.0f %9.0f\n",
                  static_cast<double>(fs::file_size(dir / "train.h5")) / 1e9,
                  static_cast<long long>(W), ew.median(), em.median(), tw.median(), tm.median());
    }
    printExponent("evaluate wall s ~ windows", n_windows, eval_s, 1.1);
    printExponent("train wall s ~ file windows", n_windows, train_s, 1.1);
  }
};

}  // namespace

int main(int argc, char** argv) {
  Bench b;
  b.iaknn = (fs::path(argv[0]).parent_path().parent_path() / "apps" / "iaknn").string();
  b.source = kSourceDir;
  b.work = fs::temp_directory_path() / "iaknn-scale-bench";
  std::string parts = "toroad,vehicles,duration,cells,dataset";
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    const auto value = [&] {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", k.c_str());
        std::exit(2);
      }
      return std::string(argv[++i]);
    };
    if (k == "--parts") {
      parts = value();
    } else if (k == "--repeats") {
      b.repeats = std::max(1, std::atoi(value().c_str()));
    } else if (k == "--work") {
      b.work = value();
    } else if (k == "--quick") {
      b.quick = true;
    } else {
      std::fprintf(stderr,
                   "usage: scale_bench [--parts toroad,vehicles,duration,cells,dataset] "
                   "[--repeats N] [--work DIR] [--quick]\n");
      return k == "-h" || k == "--help" ? 0 : 2;
    }
  }
  fs::create_directories(b.work);
  std::printf("scale_bench: %s, median of %d, work in %s%s\n", kVersion, b.repeats, b.work.c_str(),
              b.quick ? " (quick sizes)" : "");
  const std::map<std::string, std::function<void()>> run = {{"toroad", [&] { b.toroad(); }},
                                                            {"vehicles", [&] { b.vehicles(); }},
                                                            {"duration", [&] { b.duration(); }},
                                                            {"cells", [&] { b.cells(); }},
                                                            {"dataset", [&] { b.dataset(); }}};
  std::stringstream ss(parts);
  for (std::string p; std::getline(ss, p, ',');) {
    const auto it = run.find(p);
    if (it == run.end()) {
      std::fprintf(stderr, "unknown part '%s'\n", p.c_str());
      return 2;
    }
    it->second();
    std::fflush(stdout);
  }
  return 0;
}
