#include "eval/prediction_log.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <sstream>
#include <type_traits>

#include "core/error.h"
#include "core/h5_table.h"
#include "sim/window_builder.h"

namespace iaknn::eval {
namespace {

constexpr std::size_t kFlushWindows = 256;

std::string joinLines(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : "\n") + x;
  return s;
}

// A window's [L, N, C] array (the scorer's layout) appended to `out` as
// [N, C, L], the file's: each agent's coordinate over the horizon lies
// together, which shuffle + deflate compress 15 % better (smooth series).
template <class T>
void appendTimeLast(std::vector<T>& out, const std::vector<T>& in, std::size_t L, std::size_t N,
                    std::size_t C) {
  const std::size_t base = out.size();
  out.resize(base + L * N * C);
  for (std::size_t k = 0; k < L; ++k)
    for (std::size_t n = 0; n < N; ++n)
      for (std::size_t c = 0; c < C; ++c) out[base + (n * C + c) * L + k] = in[(k * N + n) * C + c];
}

// The inverse: window `i` of a file array [W, N, C, L] as [L, N, C].
template <class T>
std::vector<T> timeFirst(const std::vector<T>& in, std::size_t i, std::size_t L, std::size_t N,
                         std::size_t C) {
  std::vector<T> out(L * N * C);
  const T* w = in.data() + i * L * N * C;
  for (std::size_t k = 0; k < L; ++k)
    for (std::size_t n = 0; n < N; ++n)
      for (std::size_t c = 0; c < C; ++c) out[(k * N + n) * C + c] = w[(n * C + c) * L + k];
  return out;
}

std::vector<std::string> splitLines(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

}  // namespace

PredictionLogWriter::PredictionLogWriter(const std::filesystem::path& path, PredictionLogHeader h)
    : out_(std::make_unique<H5TableWriter>(path)), header_(std::move(h)) {
  const std::size_t L = header_.horizon_frames, N = header_.agents;
  auto& o = *out_;
  o.create("windows/frame", H5Type::kInt64);
  o.create("windows/time_s", H5Type::kFloat64);
  o.create("windows/host_id", H5Type::kInt64);
  o.create("windows/agent_ids", H5Type::kInt64, {N});
  o.create("windows/origin", H5Type::kFloat64, {2});
  o.create("windows/truth", H5Type::kFloat32, {N, 2, L});
  o.create("windows/truth_mask", H5Type::kUInt8, {N, L});
  o.create("frames/truth/step", H5Type::kInt64);
  o.create("frames/truth/id", H5Type::kInt64);
  o.create("frames/truth/state", H5Type::kFloat32, {5});
  o.create("frames/truth/class", H5Type::kUInt8);
  o.create("frames/observed/step", H5Type::kInt64);
  o.create("frames/observed/id", H5Type::kInt64);
  o.create("frames/observed/xy", H5Type::kFloat32, {2});
}

PredictionLogWriter::~PredictionLogWriter() = default;

void PredictionLogWriter::setLanes(const sim::LaneGeometry& g) {
  auto& o = *out_;
  o.create("lanes/first_point", H5Type::kInt64);
  o.create("lanes/points", H5Type::kFloat64, {2});
  o.create("lanes/width", H5Type::kFloat64);
  o.create("lanes/index", H5Type::kInt64);
  o.create("lanes/ngsim", H5Type::kInt64);
  std::vector<std::int64_t> first, index, ngsim;
  std::vector<double> points, width;
  std::vector<std::string> ids, edges, allowed;
  for (const auto& l : g.lanes) {
    first.push_back(static_cast<std::int64_t>(points.size() / 2));
    // Road frame, the frame of every position in the log.
    for (const auto& p : l.road_shape.empty() ? l.shape : l.road_shape)
      points.insert(points.end(), {p.x_m, p.y_m});
    width.push_back(l.width_m);
    index.push_back(l.index);
    ngsim.push_back(l.ngsim_lane);
    ids.push_back(l.lane_id);
    edges.push_back(l.edge_id);
    std::string a;
    for (const auto& c : l.allowed) a += (a.empty() ? "" : " ") + c;
    allowed.push_back(a);
  }
  o.append("lanes/first_point", first.data(), first.size());
  o.append("lanes/points", points.data(), points.size() / 2);
  o.append("lanes/width", width.data(), width.size());
  o.append("lanes/index", index.data(), index.size());
  o.append("lanes/ngsim", ngsim.data(), ngsim.size());
  o.attribute("lanes/first_point", "ids", joinLines(ids));
  o.attribute("lanes/first_point", "edges", joinLines(edges));
  // Empty lines matter here (a lane open to all classes).
  std::string al;
  for (std::size_t i = 0; i < allowed.size(); ++i) al += (i ? "\n" : "") + allowed[i];
  o.attribute("lanes/first_point", "allowed", al);
  o.attribute("lanes/first_point", "left_edge_y_m", g.left_edge_y_m);
}

void PredictionLogWriter::createModelArrays() {
  const std::size_t L = header_.horizon_frames, N = header_.agents;
  auto& o = *out_;
  has_cov_.assign(header_.models.size(), false);
  for (std::size_t m = 0; m < header_.models.size(); ++m) {
    const std::string g = "models/" + std::to_string(m);
    has_cov_[m] = !buffer_.empty() && !buffer_.front().cov[m].empty();
    o.create(g + "/mean", H5Type::kFloat32, {N, 2, L});
    if (has_cov_[m]) o.create(g + "/cov", H5Type::kFloat32, {N, 3, L});
    o.attribute(g + "/mean", "name", header_.models[m]);
    o.attribute(g + "/mean", "spec",
                m < header_.model_specs.size() ? header_.model_specs[m] : header_.models[m]);
  }
}

void PredictionLogWriter::addWindow(const ScoredWindow& w) {
  buffer_.push_back(w);
  if (buffer_.size() >= kFlushWindows) flush();
}

void PredictionLogWriter::addFrame(const WorldSnapshot& truth, const WorldSnapshot& observed) {
  for (const VehicleState& v : truth.vehicles) {
    const auto [cx, cy] = sim::centreOf(v);
    if (cx < header_.view_start_m || cx > header_.view_end_m) continue;
    t_step_.push_back(truth.step);
    t_id_.push_back(v.id);
    t_state_.insert(
        t_state_.end(),
        {static_cast<float>(cx), static_cast<float>(cy), static_cast<float>(v.heading_rad),
         static_cast<float>(v.length_m), static_cast<float>(v.width_m)});
    t_class_.push_back(static_cast<std::uint8_t>(static_cast<int>(v.vclass) + (v.hov ? 16 : 0)));
  }
  for (const VehicleState& v : observed.vehicles) {
    const auto [cx, cy] = sim::centreOf(v);
    if (cx < header_.view_start_m || cx > header_.view_end_m) continue;
    o_step_.push_back(observed.step);
    o_id_.push_back(v.id);
    o_xy_.insert(o_xy_.end(), {static_cast<float>(cx), static_cast<float>(cy)});
  }
  if (t_step_.size() >= 16384) flush();
}

void PredictionLogWriter::flush() {
  auto& o = *out_;
  const std::size_t W = buffer_.size();
  if (has_cov_.empty() && W > 0) createModelArrays();
  if (W > 0) {
    std::vector<std::int64_t> frame, host, ids;
    std::vector<double> time, origin;
    std::vector<float> truth;
    std::vector<std::uint8_t> mask;
    const std::size_t L = header_.horizon_frames, N = header_.agents;
    for (const auto& w : buffer_) {
      frame.push_back(w.frame);
      host.push_back(w.host_id);
      time.push_back(w.time_s);
      origin.insert(origin.end(), {w.origin_x_m, w.origin_y_m});
      ids.insert(ids.end(), w.agent_ids.begin(), w.agent_ids.end());
      appendTimeLast(truth, w.truth, L, N, 2);
      appendTimeLast(mask, w.truth_mask, L, N, 1);
    }
    o.append("windows/frame", frame.data(), W);
    o.append("windows/time_s", time.data(), W);
    o.append("windows/host_id", host.data(), W);
    o.append("windows/agent_ids", ids.data(), W);
    o.append("windows/origin", origin.data(), W);
    o.append("windows/truth", truth.data(), W);
    o.append("windows/truth_mask", mask.data(), W);
    for (std::size_t m = 0; m < header_.models.size(); ++m) {
      const std::string g = "models/" + std::to_string(m);
      std::vector<float> mean, cov;
      for (const auto& w : buffer_) {
        appendTimeLast(mean, w.mean[m], L, N, 2);
        if (has_cov_[m]) appendTimeLast(cov, w.cov[m], L, N, 3);
      }
      o.append(g + "/mean", mean.data(), W);
      if (has_cov_[m]) o.append(g + "/cov", cov.data(), W);
    }
    windows_ += static_cast<std::int64_t>(W);
    buffer_.clear();
  }
  o.append("frames/truth/step", t_step_.data(), t_step_.size());
  o.append("frames/truth/id", t_id_.data(), t_id_.size());
  o.append("frames/truth/state", t_state_.data(), t_step_.size());
  o.append("frames/truth/class", t_class_.data(), t_step_.size());
  o.append("frames/observed/step", o_step_.data(), o_step_.size());
  o.append("frames/observed/id", o_id_.data(), o_id_.size());
  o.append("frames/observed/xy", o_xy_.data(), o_step_.size());
  t_step_.clear();
  t_id_.clear();
  t_state_.clear();
  t_class_.clear();
  o_step_.clear();
  o_id_.clear();
  o_xy_.clear();
}

void PredictionLogWriter::close() {
  flush();
  if (has_cov_.empty()) createModelArrays();  // a run without predictions
  auto& o = *out_;
  const auto& h = header_;
  o.attribute("", "format", std::string("iaknn-predictions"));
  o.attribute("", "format_version", static_cast<std::int64_t>(kPredictionLogVersion));
  o.attribute("", "dt_s", h.dt_s);
  o.attribute("", "history_frames", static_cast<std::int64_t>(h.history_frames));
  o.attribute("", "horizon_frames", static_cast<std::int64_t>(h.horizon_frames));
  o.attribute("", "agents", static_cast<std::int64_t>(h.agents));
  o.attribute("", "models", joinLines(h.models));
  o.attribute("", "model_specs", joinLines(h.model_specs));
  o.attribute("", "scenario", h.scenario);
  o.attribute("", "network", h.network);
  o.attribute("", "seed", static_cast<std::int64_t>(h.seed));
  o.attribute("", "sensor_profile", h.sensor_profile);
  o.attribute("", "noise_scale", h.noise_scale);
  if (!h.sensor_overrides.empty()) {
    std::string text;
    for (const auto& [k, v] : h.sensor_overrides) {
      char b[64];
      std::snprintf(b, sizeof b, "%.17g", v);
      text += (text.empty() ? "" : "\n") + k + "=" + b;
    }
    o.attribute("", "sensor_overrides", text);
  }
  o.attribute("", "cadence_s", h.cadence_s);
  o.attribute("", "software_version", h.software_version);
  o.attribute("", "configuration", h.configuration);
  o.attribute("", "view_start_m", h.view_start_m);
  o.attribute("", "view_end_m", h.view_end_m);
  o.commit();
}

namespace {

// Throws InputError naming the file.
using Fail = std::function<void(const std::string&)>;

// The file's attributes; the window arrays' layout in *time_last.
PredictionLogHeader readHeader(const H5TableReader& r, const Fail& fail, bool* time_last) {
  PredictionLogHeader h;
  const int version = static_cast<int>(r.numberAttribute("", "format_version"));
  if (version != 1 && version != kPredictionLogVersion) {
    fail("format_version " + std::to_string(version) + " is not supported (this build reads 1 to " +
         std::to_string(kPredictionLogVersion) + ")");
  }
  // Version 1 stored the window arrays as [W, L, N, C], the scorer's own
  // layout; version 2 stores [W, N, C, L].
  *time_last = version >= 2;
  h.dt_s = r.numberAttribute("", "dt_s");
  h.history_frames = static_cast<int>(r.numberAttribute("", "history_frames"));
  h.horizon_frames = static_cast<int>(r.numberAttribute("", "horizon_frames"));
  h.agents = static_cast<int>(r.numberAttribute("", "agents"));
  h.models = splitLines(r.stringAttribute("", "models"));
  h.model_specs = splitLines(r.stringAttribute("", "model_specs"));
  h.scenario = r.stringAttribute("", "scenario");
  h.network = r.stringAttribute("", "network");
  h.seed = static_cast<std::uint64_t>(r.numberAttribute("", "seed"));
  h.sensor_profile = r.stringAttribute("", "sensor_profile");
  h.noise_scale = r.numberAttribute("", "noise_scale");
  if (r.hasAttribute("", "sensor_overrides")) {
    for (const std::string& line : splitLines(r.stringAttribute("", "sensor_overrides"))) {
      const auto eq = line.find('=');
      if (eq == std::string::npos)
        fail("attribute sensor_overrides: line '" + line + "' is not FIELD=VALUE");
      h.sensor_overrides.emplace_back(line.substr(0, eq),
                                      std::strtod(line.c_str() + eq + 1, nullptr));
    }
  }
  h.cadence_s = r.numberAttribute("", "cadence_s");
  h.software_version = r.stringAttribute("", "software_version");
  h.configuration = r.stringAttribute("", "configuration");
  h.view_start_m = r.numberAttribute("", "view_start_m");
  h.view_end_m = r.numberAttribute("", "view_end_m");
  if (h.horizon_frames <= 0 || h.agents <= 0 || h.horizon_frames > 10000 || h.agents > 1000)
    fail("implausible window shape");

  return h;
}

// windows/ and models/: every scored window, in the scorer's [L, N, C] layout.
void readWindows(const H5TableReader& r, const Fail& fail, bool time_last, PredictionLog& log) {
  const PredictionLogHeader& h = log.header;
  const std::size_t L = h.horizon_frames, N = h.agents, M = h.models.size();
  const auto frame = r.int64s("windows/frame");
  const std::size_t W = frame.size();
  const auto time = r.doubles("windows/time_s");
  const auto host = r.int64s("windows/host_id");
  const auto ids = r.int64s("windows/agent_ids");
  const auto origin = r.doubles("windows/origin");
  const auto truth = r.floats("windows/truth");
  const auto mask = r.bytes("windows/truth_mask");
  if (time.size() != W || host.size() != W || ids.size() != W * N || origin.size() != W * 2 ||
      truth.size() != W * L * N * 2 || mask.size() != W * L * N) {
    fail("the windows/ arrays disagree in length");
  }
  std::vector<std::vector<float>> mean(M), cov(M);
  for (std::size_t m = 0; m < M; ++m) {
    const std::string g = "models/" + std::to_string(m);
    mean[m] = r.floats(g + "/mean");
    if (mean[m].size() != W * L * N * 2) fail("array " + g + "/mean has the wrong length");
    if (r.has(g + "/cov")) {
      cov[m] = r.floats(g + "/cov");
      if (cov[m].size() != W * L * N * 3) fail("array " + g + "/cov has the wrong length");
    }
  }
  log.windows.resize(W);
  for (std::size_t i = 0; i < W; ++i) {
    ScoredWindow& w = log.windows[i];
    w.frame = frame[i];
    w.time_s = time[i];
    w.host_id = host[i];
    w.origin_x_m = origin[i * 2];
    w.origin_y_m = origin[i * 2 + 1];
    w.agent_ids.assign(ids.begin() + i * N, ids.begin() + (i + 1) * N);
    auto window = [&](const auto& a, std::size_t C) {
      using T = typename std::decay_t<decltype(a)>::value_type;
      if (time_last) return timeFirst(a, i, L, N, C);
      return std::vector<T>(a.begin() + i * L * N * C, a.begin() + (i + 1) * L * N * C);
    };
    w.truth = window(truth, 2);
    w.truth_mask = window(mask, 1);
    w.mean.resize(M);
    w.cov.resize(M);
    for (std::size_t m = 0; m < M; ++m) {
      w.mean[m] = window(mean[m], 2);
      if (!cov[m].empty()) w.cov[m] = window(cov[m], 3);
    }
  }
}

void readTruthFrames(const H5TableReader& r, const Fail& fail, PredictionLog& log) {
  const auto ts = r.int64s("frames/truth/step");
  const auto tid = r.int64s("frames/truth/id");
  const auto tst = r.floats("frames/truth/state");
  const auto tcl = r.bytes("frames/truth/class");
  if (tid.size() != ts.size() || tst.size() != ts.size() * 5 || tcl.size() != ts.size()) {
    fail("the frames/truth arrays disagree in length");
  }
  for (std::size_t i = 0; i < ts.size(); ++i) {
    log.truth[ts[i]].push_back({tid[i], tst[i * 5], tst[i * 5 + 1], tst[i * 5 + 2], tst[i * 5 + 3],
                                tst[i * 5 + 4], tcl[i]});
  }
}

void readObservedFrames(const H5TableReader& r, const Fail& fail, PredictionLog& log) {
  const auto os = r.int64s("frames/observed/step");
  const auto oid = r.int64s("frames/observed/id");
  const auto oxy = r.floats("frames/observed/xy");
  if (oid.size() != os.size() || oxy.size() != os.size() * 2)
    fail("the frames/observed arrays disagree in length");
  for (std::size_t i = 0; i < os.size(); ++i)
    log.observed[os[i]].push_back({oid[i], oxy[i * 2], oxy[i * 2 + 1]});
}

// lanes/: the lane shapes in the road frame, for the renderer.
void readLanes(const H5TableReader& r, const Fail& fail, PredictionLog& log) {
  const auto first = r.int64s("lanes/first_point");
  const auto points = r.doubles("lanes/points");
  const auto width = r.doubles("lanes/width");
  const auto index = r.int64s("lanes/index");
  const auto ngsim = r.int64s("lanes/ngsim");
  const auto ids = splitLines(r.stringAttribute("lanes/first_point", "ids"));
  const auto edges = splitLines(r.stringAttribute("lanes/first_point", "edges"));
  std::vector<std::string> allowed;
  {
    const std::string al = r.stringAttribute("lanes/first_point", "allowed");
    std::size_t pos = 0;
    while (true) {
      const auto nl = al.find('\n', pos);
      allowed.push_back(al.substr(pos, nl == std::string::npos ? std::string::npos : nl - pos));
      if (nl == std::string::npos) break;
      pos = nl + 1;
    }
  }
  const std::size_t nl = first.size();
  if (width.size() != nl || index.size() != nl || ngsim.size() != nl || ids.size() != nl ||
      edges.size() != nl || (nl > 0 && allowed.size() != nl)) {
    fail("the lanes/ arrays disagree in length");
  }
  log.lanes.left_edge_y_m = r.numberAttribute("lanes/first_point", "left_edge_y_m");
  for (std::size_t i = 0; i < nl; ++i) {
    sim::LaneShape l;
    l.lane_id = ids[i];
    l.edge_id = edges[i];
    l.index = static_cast<int>(index[i]);
    l.ngsim_lane = static_cast<int>(ngsim[i]);
    l.width_m = width[i];
    const std::int64_t end =
        i + 1 < nl ? first[i + 1] : static_cast<std::int64_t>(points.size() / 2);
    if (first[i] < 0 || end < first[i] || static_cast<std::size_t>(end) * 2 > points.size())
      fail("bad lane points");
    for (std::int64_t p = first[i]; p < end; ++p)
      l.road_shape.push_back({points[p * 2], points[p * 2 + 1]});
    std::istringstream in(allowed[i]);
    for (std::string c; in >> c;) l.allowed.push_back(c);
    log.lanes.lanes.push_back(std::move(l));
  }
}

}  // namespace

PredictionLog readPredictionLog(const std::filesystem::path& path) {
  H5TableReader r(path);
  const Fail fail = [&](const std::string& what) {
    throw InputError("predictions file '" + path.string() + "': " + what);
  };
  if (!r.has("windows/frame") || r.stringAttribute("", "format") != "iaknn-predictions") {
    fail("not an iaknn predictions file (expected attribute format = iaknn-predictions)");
  }
  PredictionLog log;
  bool time_last = true;
  log.header = readHeader(r, fail, &time_last);
  readWindows(r, fail, time_last, log);
  readTruthFrames(r, fail, log);
  if (r.has("lanes/first_point")) readLanes(r, fail, log);
  readObservedFrames(r, fail, log);
  return log;
}

std::vector<MetricsAccumulator> rescore(const PredictionLog& log) {
  const int L = log.header.horizon_frames, N = log.header.agents;
  const int M = static_cast<int>(log.header.models.size());
  std::vector<MetricsAccumulator> out(M, MetricsAccumulator(L, log.header.dt_s));
  for (const ScoredWindow& w : log.windows) {
    for (int m = 0; m < M; ++m) {
      bool host_scored = false;
      for (int n = 0; n < N; ++n) {
        if (w.agent_ids[n] < 0) continue;
        double sum = 0, last = 0;
        int reached = 0;
        for (int k = 0; k < L; ++k) {
          const std::size_t pi = static_cast<std::size_t>(k) * N + n;
          if (!w.truth_mask[pi]) continue;
          const double dx = w.mean[m][pi * 2] - w.truth[pi * 2];
          const double dy = w.mean[m][pi * 2 + 1] - w.truth[pi * 2 + 1];
          out[m].addPoint(k, n == 0, dx, dy, w.cov[m].empty() ? nullptr : &w.cov[m][pi * 3]);
          last = std::hypot(dx, dy);
          sum += last;
          ++reached;
        }
        if (reached == 0) continue;
        if (n == 0) host_scored = true;
        out[m].addTrajectory(n == 0, sum / reached,
                             w.truth_mask[static_cast<std::size_t>(L - 1) * N + n] != 0, last);
      }
      out[m].addWindow();
      if (!host_scored) out[m].addDropped();
    }
  }
  return out;
}

}  // namespace iaknn::eval
