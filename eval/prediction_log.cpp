#include "eval/prediction_log.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <sstream>
#include <type_traits>
#include <unordered_map>

#include "core/error.h"
#include "core/h5_table.h"
#include "sim/window_builder.h"

namespace iaknn::eval {
namespace {

constexpr std::size_t kFlushWindows = 256;

std::size_t storedAgents(const PredictionLogHeader& h) {
  return h.host_only ? 1 : static_cast<std::size_t>(h.agents);
}

// The first `n` agents of a window: its [L, N, C] array cut to [L, n, C].
template <class T>
std::vector<T> firstAgents(const std::vector<T>& in, std::size_t L, std::size_t N, std::size_t n,
                           std::size_t C) {
  if (n == N) return in;
  std::vector<T> out;
  out.reserve(L * n * C);
  for (std::size_t k = 0; k < L; ++k)
    out.insert(out.end(), in.begin() + (k * N) * C, in.begin() + (k * N + n) * C);
  return out;
}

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
  const std::size_t L = header_.horizon_frames, N = storedAgents(header_);
  auto& o = *out_;
  o.create("windows/frame", H5Type::kInt64);
  o.create("windows/time_s", H5Type::kFloat64);
  o.create("windows/host_id", H5Type::kInt64);
  o.create("windows/agent_ids", H5Type::kInt64, {N});
  o.create("windows/origin", H5Type::kFloat64, {2});
  o.create("windows/truth_mask", H5Type::kUInt8, {N, L});
  // When the other agents are not stored, nor is when each window completed.
  if (header_.host_only) o.create("windows/complete_step", H5Type::kInt64);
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
  const std::size_t L = header_.horizon_frames, N = storedAgents(header_);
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
  const std::size_t L = header_.horizon_frames, N = header_.agents, n = storedAgents(header_);
  ScoredWindow kept;
  kept.frame = w.frame;
  kept.time_s = w.time_s;
  kept.host_id = w.host_id;
  kept.origin_x_m = w.origin_x_m;
  kept.origin_y_m = w.origin_y_m;
  kept.complete_step = w.complete_step;
  kept.agent_ids.assign(w.agent_ids.begin(), w.agent_ids.begin() + n);
  kept.truth_mask = firstAgents(w.truth_mask, L, N, n, 1);
  for (std::size_t m = 0; m < w.mean.size(); ++m) {
    kept.mean.push_back(firstAgents(w.mean[m], L, N, n, 2));
    kept.cov.push_back(w.cov[m].empty() ? std::vector<float>{} : firstAgents(w.cov[m], L, N, n, 3));
  }
  // The rows its truth is made of, wherever the agents were.
  for (std::size_t k = 0; k < L; ++k)
    for (std::size_t a = 0; a < n; ++a)
      if (kept.truth_mask[k * n + a])
        needed_[w.frame + 1 + static_cast<std::int64_t>(k)].push_back(kept.agent_ids[a]);
  buffer_.push_back(std::move(kept));
  if (buffer_.size() >= kFlushWindows) flush();
}

void PredictionLogWriter::addFrame(const WorldSnapshot& truth, const WorldSnapshot& observed) {
  for (const VehicleState& v : observed.vehicles) {
    const auto [cx, cy] = sim::centreOf(v);
    if (cx < header_.view_start_m || cx > header_.view_end_m) continue;
    o_step_.push_back(observed.step);
    o_id_.push_back(v.id);
    o_xy_.insert(o_xy_.end(), {static_cast<float>(cx), static_cast<float>(cy)});
  }
  // Windows complete by their last future frame, horizon_frames steps after
  // their first: once this step is added, a step that far back can be
  // needed by no window still to come.
  pending_.push_back({truth.step, truth.vehicles});
  while (!pending_.empty() && pending_.front().step <= truth.step - header_.horizon_frames) {
    emitTruth(pending_.front());
    pending_.pop_front();
  }
  if (t_step_.size() >= 16384) flush();
}

void PredictionLogWriter::emitTruth(const PendingStep& p) {
  std::vector<std::int64_t> ids;
  if (const auto it = needed_.find(p.step); it != needed_.end()) {
    ids = std::move(it->second);
    std::sort(ids.begin(), ids.end());
    needed_.erase(it);
  }
  for (const VehicleState& v : p.truth) {
    const auto [cx, cy] = sim::centreOf(v);
    const bool in_view = cx >= header_.view_start_m && cx <= header_.view_end_m;
    if (!in_view && !std::binary_search(ids.begin(), ids.end(), v.id)) continue;
    const auto [fx, fy] = sim::recordedCentreOf(v);
    t_step_.push_back(p.step);
    t_id_.push_back(v.id);
    t_state_.insert(t_state_.end(),
                    {fx, fy, static_cast<float>(v.heading_rad), static_cast<float>(v.length_m),
                     static_cast<float>(v.width_m)});
    t_class_.push_back(static_cast<std::uint8_t>(static_cast<int>(v.vclass) + (v.hov ? 16 : 0)));
  }
}

void PredictionLogWriter::flush() {
  auto& o = *out_;
  const std::size_t W = buffer_.size();
  if (has_cov_.empty() && W > 0) createModelArrays();
  if (W > 0) {
    std::vector<std::int64_t> frame, host, ids, complete;
    std::vector<double> time, origin;
    std::vector<std::uint8_t> mask;
    const std::size_t L = header_.horizon_frames, N = storedAgents(header_);
    for (const auto& w : buffer_) {
      frame.push_back(w.frame);
      complete.push_back(w.complete_step);
      host.push_back(w.host_id);
      time.push_back(w.time_s);
      origin.insert(origin.end(), {w.origin_x_m, w.origin_y_m});
      ids.insert(ids.end(), w.agent_ids.begin(), w.agent_ids.end());
      appendTimeLast(mask, w.truth_mask, L, N, 1);
    }
    o.append("windows/frame", frame.data(), W);
    o.append("windows/time_s", time.data(), W);
    o.append("windows/host_id", host.data(), W);
    o.append("windows/agent_ids", ids.data(), W);
    o.append("windows/origin", origin.data(), W);
    o.append("windows/truth_mask", mask.data(), W);
    if (header_.host_only) o.append("windows/complete_step", complete.data(), W);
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
  for (const PendingStep& p : pending_) emitTruth(p);
  pending_.clear();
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
  o.attribute("", "record", std::string(h.host_only ? "host" : "full"));
  o.commit();
}

namespace {

// Throws InputError naming the file.
using Fail = std::function<void(const std::string&)>;

// The file's attributes; the window arrays' layout in *time_last.
PredictionLogHeader readHeader(const H5TableReader& r, const Fail& fail, int* version_out) {
  PredictionLogHeader h;
  const int version = static_cast<int>(r.numberAttribute("", "format_version"));
  if (version < 1 || version > kPredictionLogVersion) {
    fail("format_version " + std::to_string(version) + " is not supported (this build reads 1 to " +
         std::to_string(kPredictionLogVersion) + ")");
  }
  *version_out = version;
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
  if (r.hasAttribute("", "record")) {
    const std::string record = r.stringAttribute("", "record");
    if (record != "full" && record != "host")
      fail("attribute record is '" + record + "'; allowed: full, host");
    h.host_only = record == "host";
  }
  if (h.horizon_frames <= 0 || h.agents <= 0 || h.horizon_frames > 10000 || h.agents > 1000)
    fail("implausible window shape");

  return h;
}

// A window's truth from the truth rows (format version 3): each agent in
// the scene frame at every future frame it reached, as the online scorer
// computed it. A reached frame without its row is an inconsistent file.
struct StepId {
  std::int64_t step, id;
  bool operator==(const StepId& o) const { return step == o.step && id == o.id; }
};
struct StepIdHash {
  std::size_t operator()(const StepId& k) const {
    return std::hash<std::int64_t>()(k.step * 1000003 + k.id);
  }
};
using TruthIndex = std::unordered_map<StepId, const TruthRow*, StepIdHash>;

TruthIndex indexTruth(const PredictionLog& log) {
  TruthIndex index;
  for (const auto& [step, rows] : log.truth)
    for (const TruthRow& t : rows) index.emplace(StepId{step, t.id}, &t);
  return index;
}

void truthFromFrames(const TruthIndex& index, std::size_t L, const Fail& fail, std::size_t i,
                     ScoredWindow& w) {
  const std::size_t N = w.agent_ids.size();
  w.truth.assign(L * N * 2, 0.0f);
  for (std::size_t k = 0; k < L; ++k) {
    for (std::size_t n = 0; n < N; ++n) {
      const std::size_t pi = k * N + n;
      if (!w.truth_mask[pi]) continue;
      const auto it = index.find({w.frame + 1 + static_cast<std::int64_t>(k), w.agent_ids[n]});
      const TruthRow* row = it == index.end() ? nullptr : it->second;
      if (!row) {
        fail("window " + std::to_string(i) + ": agent " + std::to_string(w.agent_ids[n]) +
             " reached future frame " + std::to_string(k) + " but frames/truth has no row of it");
      }
      sim::toScene(row->cx_m, row->cy_m, w.origin_x_m, w.origin_y_m, &w.truth[pi * 2],
                   &w.truth[pi * 2 + 1]);
    }
  }
}

// windows/ and models/: every scored window, in the scorer's [L, N, C] layout.
void readWindows(const H5TableReader& r, const Fail& fail, int version, PredictionLog& log) {
  const PredictionLogHeader& h = log.header;
  // Version 1 stored the window arrays as [W, L, N, C], the scorer's own
  // layout; later versions [W, N, C, L].
  const bool time_last = version >= 2;
  const std::size_t L = h.horizon_frames, N = storedAgents(h), M = h.models.size();
  const auto frame = r.int64s("windows/frame");
  const std::size_t W = frame.size();
  const auto time = r.doubles("windows/time_s");
  const auto host = r.int64s("windows/host_id");
  const auto ids = r.int64s("windows/agent_ids");
  const auto origin = r.doubles("windows/origin");
  const auto truth = version < 3 ? r.floats("windows/truth") : std::vector<float>{};
  const auto mask = r.bytes("windows/truth_mask");
  const auto complete = r.has("windows/complete_step") ? r.int64s("windows/complete_step")
                                                       : std::vector<std::int64_t>{};
  if (time.size() != W || host.size() != W || ids.size() != W * N || origin.size() != W * 2 ||
      (version < 3 && truth.size() != W * L * N * 2) || mask.size() != W * L * N ||
      (!complete.empty() && complete.size() != W)) {
    fail("the windows/ arrays disagree in length");
  }
  if (h.host_only && complete.empty()) fail("a host-only file lacks windows/complete_step");
  const TruthIndex index = version >= 3 ? indexTruth(log) : TruthIndex{};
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
    if (!complete.empty()) w.complete_step = complete[i];
    w.agent_ids.assign(ids.begin() + i * N, ids.begin() + (i + 1) * N);
    auto window = [&](const auto& a, std::size_t C) {
      using T = typename std::decay_t<decltype(a)>::value_type;
      if (time_last) return timeFirst(a, i, L, N, C);
      return std::vector<T>(a.begin() + i * L * N * C, a.begin() + (i + 1) * L * N * C);
    };
    w.truth_mask = window(mask, 1);
    if (version < 3) {
      w.truth = window(truth, 2);
    } else {
      truthFromFrames(index, L, fail, i, w);
    }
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
  int version = 0;
  log.header = readHeader(r, fail, &version);
  readTruthFrames(r, fail, log);  // version 3 builds the windows' truth from it
  readWindows(r, fail, version, log);
  if (r.has("lanes/first_point")) readLanes(r, fail, log);
  readObservedFrames(r, fail, log);
  return log;
}

namespace {

// The step at which the online scorer completed window w: stored for a
// host-only file; else after its last future frame, or at the first frame
// none of its agents reached.
std::int64_t completeStep(const ScoredWindow& w, int L) {
  if (w.complete_step >= 0) return w.complete_step;
  const std::size_t N = w.agent_ids.size();
  int reached = -1;
  for (int k = 0; k < L; ++k)
    for (std::size_t n = 0; n < N; ++n)
      if (w.truth_mask[static_cast<std::size_t>(k) * N + n]) reached = k;
  return w.frame + 1 + (reached == L - 1 ? reached : reached + 1);
}

}  // namespace

std::vector<MetricsAccumulator> rescore(const PredictionLog& log) {
  const int L = log.header.horizon_frames;
  const int M = static_cast<int>(log.header.models.size());
  std::vector<MetricsAccumulator> out(M, MetricsAccumulator(L, log.header.dt_s));
  // Each frame's squared errors in window order, as the scorer added them
  // (at each step, the windows in submission order, which is the log's);
  // each window's trajectory sums when it completed, ties in window order.
  struct Trajectory {
    std::int64_t complete_step;
    std::size_t window;
    int model;
    bool host;
    double mean_d, last_d;
    bool complete;
  };
  std::vector<Trajectory> trajectories;
  std::vector<std::pair<std::int64_t, std::size_t>> finished;  // (complete step, window)
  for (std::size_t i = 0; i < log.windows.size(); ++i) {
    const ScoredWindow& w = log.windows[i];
    const int N = static_cast<int>(w.agent_ids.size());
    const std::int64_t c = completeStep(w, L);
    finished.emplace_back(c, i);
    for (int m = 0; m < M; ++m) {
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
        trajectories.push_back({c, i, m, n == 0, sum / reached, last,
                                w.truth_mask[static_cast<std::size_t>(L - 1) * N + n] != 0});
      }
    }
  }
  std::stable_sort(
      trajectories.begin(), trajectories.end(),
      [](const Trajectory& a, const Trajectory& b) { return a.complete_step < b.complete_step; });
  for (const Trajectory& t : trajectories)
    out[t.model].addTrajectory(t.host, t.mean_d, t.complete, t.last_d);
  for (const auto& [c, i] : finished) {
    const ScoredWindow& w = log.windows[i];
    const int N = static_cast<int>(w.agent_ids.size());
    bool host_scored = false;
    for (int k = 0; k < L; ++k)
      host_scored = host_scored || w.truth_mask[static_cast<std::size_t>(k) * N];
    for (int m = 0; m < M; ++m) {
      out[m].addWindow();
      if (!host_scored) out[m].addDropped();
    }
  }
  return out;
}

}  // namespace iaknn::eval
