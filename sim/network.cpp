#include "sim/network.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>

#include "core/build_config.h"
#include "core/checksum.h"
#include "core/error.h"
#include "core/names.h"
#include "core/yaml_reader.h"

namespace iaknn::sim {
namespace {

namespace fs = std::filesystem;

constexpr const char* kDescriptorName = "network.yaml";

fs::path catalogueDir() { return fs::path(kNetworkSourceDir); }

// Where CMake puts the catalogue's built nets; IAKNN_NETWORK_DIR overrides it
// (installed copies, tests).
fs::path builtDir() {
  const char* dir = std::getenv("IAKNN_NETWORK_DIR");
  return fs::path(dir && *dir ? dir : kNetworkDir);
}

fs::path cacheDir() {
  if (const char* d = std::getenv("IAKNN_CACHE_DIR"); d && *d) return fs::path(d) / "networks";
  if (const char* d = std::getenv("XDG_CACHE_HOME"); d && *d)
    return fs::path(d) / "iaknn" / "networks";
  if (const char* d = std::getenv("HOME"); d && *d)
    return fs::path(d) / ".cache" / "iaknn" / "networks";
  return fs::temp_directory_path() / "iaknn-cache" / "networks";
}

std::vector<std::string> splitOptions(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == ';') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

std::string readFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream o;
  o << in.rdbuf();
  return o.str();
}

double polylineLength(const std::vector<Point2>& pts) {
  double len = 0.0;
  for (std::size_t i = 1; i < pts.size(); ++i) {
    len += std::hypot(pts[i].x_m - pts[i - 1].x_m, pts[i].y_m - pts[i - 1].y_m);
  }
  return len;
}

std::string lastLines(const std::string& text, int n) {
  std::size_t pos = text.size();
  for (int i = 0; i < n && pos > 0; ++i) {
    pos = text.rfind('\n', pos - 1);
    if (pos == std::string::npos) return text;
  }
  return text.substr(pos + 1);
}

// Runs netconvert on a descriptor's plain-XML sources into the cache, keyed
// by the sources' content and the options, so an edit rebuilds and a rerun
// does not.
fs::path buildNet(const YamlReader& r, const std::string& name,
                  const std::vector<std::string>& inputs, const std::vector<fs::path>& files,
                  const std::vector<std::string>& extra_options) {
  std::vector<std::string> options = splitOptions(kNetconvertOptions);
  options.insert(options.end(), extra_options.begin(), extra_options.end());
  Sha256 h;
  h.update(std::string(kNetconvertBinary)).update("\n");
  for (const auto& o : options) h.update(o).update("\n");
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    h.update(inputs[i]).update("\n").update(files[i].filename().string()).update("\n");
    h.update(readFile(files[i])).update("\n");
  }
  const fs::path dir = cacheDir();
  const fs::path out = dir / (name + "-" + h.hex().substr(0, 16) + ".net.xml");
  if (fs::exists(out)) return out;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    r.fail("sources", "cannot create the network cache '" + dir.string() + "' (" + ec.message() +
                          "); set IAKNN_CACHE_DIR");
  const std::string stem = "." + out.filename().string() + "." + std::to_string(::getpid());
  const fs::path tmp = dir / (stem + ".tmp");
  const fs::path log = dir / (stem + ".log");
  std::vector<std::string> args = {kNetconvertBinary};
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    args.push_back(inputs[i]);
    args.push_back(files[i].string());
  }
  args.insert(args.end(), options.begin(), options.end());
  args.push_back("--output-file");
  args.push_back(tmp.string());
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
    }
    if (*kNetconvertSumoHome) ::setenv("SUMO_HOME", kNetconvertSumoHome, 1);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  int status = 0;
  if (pid < 0 || ::waitpid(pid, &status, 0) < 0) r.fail("sources", "cannot run netconvert");
  const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0 && fs::exists(tmp);
  const std::string text = readFile(log);
  fs::remove(log, ec);
  if (!ok) {
    fs::remove(tmp, ec);
    r.fail("sources", "netconvert failed (" +
                          (WIFEXITED(status) ? "exit " + std::to_string(WEXITSTATUS(status))
                                             : std::string("killed")) +
                          ") on these sources:\n" + lastLines(text, 8));
  }
  fs::rename(tmp, out);
  return out;
}

std::vector<std::string> stringList(const YamlReader& r, const YAML::Node& n,
                                    const std::string& field, bool allow_scalar) {
  std::vector<std::string> out;
  if (allow_scalar && n.IsScalar()) return {r.string(n, field)};
  if (!n.IsSequence() || n.size() == 0) {
    r.fail(field, "value " + YamlReader::render(n) + " must be a non-empty list of names");
  }
  for (std::size_t i = 0; i < n.size(); ++i) {
    out.push_back(r.string(n[i], field + "[" + std::to_string(i) + "]"));
  }
  return out;
}

int wholeNumber(const YamlReader& r, const YAML::Node& n, const std::string& field, int lo,
                int hi) {
  const double v = r.number(n, field, lo, hi);
  if (std::floor(v) != v) {
    r.fail(field, "value " + YamlReader::render(n) + " must be a whole number in [" +
                      std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
  return static_cast<int>(v);
}

std::string someEdges(const NetFile& net) {
  std::string out;
  int k = 0;
  for (const auto& [id, e] : net.edges) {
    if (k++ == 12) return out + ", ... (" + std::to_string(net.edges.size()) + " in all)";
    out += (out.empty() ? "" : ", ") + id;
  }
  return out;
}

const NetEdge& requireEdge(const YamlReader& r, const Network& n, const std::string& field,
                           const std::string& id) {
  const NetEdge* e = n.net->edge(id);
  if (e == nullptr) {
    r.fail(field, "edge '" + id + "' is not in " + n.net_file.string() +
                      "; its edges: " + someEdges(*n.net));
  }
  return *e;
}

void requireConnected(const YamlReader& r, const Network& n, const std::string& field,
                      const std::vector<std::string>& edges) {
  for (std::size_t i = 0; i < edges.size(); ++i) {
    requireEdge(r, n, field + "[" + std::to_string(i) + "]", edges[i]);
    if (i > 0 && !n.net->connections.count({edges[i - 1], edges[i]})) {
      std::string next;
      for (const auto& [a, b] : n.net->connections) {
        if (a == edges[i - 1]) next += (next.empty() ? "" : ", ") + b;
      }
      r.fail(field, "does not connect: no lane of edge '" + edges[i - 1] + "' leads to '" +
                        edges[i] + "'; from '" + edges[i - 1] +
                        "' one can reach: " + (next.empty() ? "(nothing)" : next));
    }
  }
}

bool validId(const std::string& s) { return isPlainName(s); }

bool validDepartSpeed(const std::string& s) {
  static const std::set<std::string> kWords = {"desired", "max",        "avg",
                                               "random",  "speedLimit", "last"};
  if (kWords.count(s)) return true;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  return !s.empty() && end && *end == '\0' && std::isfinite(v) && v >= 0.0 && v <= 100.0;
}

// The sections of a network descriptor, each read by one function of
// loadNetwork in the order they depend on each other.

// The net: a ready .net.xml, or plain-XML sources for netconvert.
void readNet(const YamlReader& r, const YAML::Node& root, const fs::path& dir, bool catalogue,
             Network& n) {
  const bool has_net = root["net_file"].IsDefined(), has_sources = root["sources"].IsDefined();
  if (has_net == has_sources)
    r.fail(has_net ? "net_file" : "sources", "give exactly one of net_file and sources");
  if (root["netconvert_options"].IsDefined() && !has_sources) {
    r.fail("netconvert_options", "applies to sources only, not to a ready net_file");
  }
  if (has_net) {
    n.net_file = dir / r.string(root["net_file"], "net_file");
    if (!fs::is_regular_file(n.net_file)) {
      r.fail("net_file", "file '" + n.net_file.string() + "' does not exist");
    }
  } else {
    const YAML::Node s = root["sources"];
    r.checkKeys(s, "sources", {"nodes", "edges", "connections", "types"});
    if (!s["nodes"].IsDefined() || !s["edges"].IsDefined()) {
      r.fail("sources", "needs nodes and edges files (connections and types are optional)");
    }
    std::vector<std::string> inputs;
    std::vector<fs::path> files;
    for (const auto& [key, option] :
         std::vector<std::pair<std::string, std::string>>{{"nodes", "--node-files"},
                                                          {"edges", "--edge-files"},
                                                          {"connections", "--connection-files"},
                                                          {"types", "--type-files"}}) {
      if (!s[key].IsDefined()) continue;
      for (const auto& f : stringList(r, s[key], "sources." + key, true)) {
        const fs::path p = dir / f;
        if (!fs::is_regular_file(p))
          r.fail("sources." + key, "file '" + p.string() + "' does not exist");
        inputs.push_back(option);
        files.push_back(p);
      }
    }
    std::vector<std::string> extra;
    if (root["netconvert_options"].IsDefined()) {
      extra = stringList(r, root["netconvert_options"], "netconvert_options", false);
    }
    const fs::path built = builtDir() / (n.name + ".net.xml");
    if (catalogue && extra.empty()) {
      // Built by CMake (networks/CMakeLists.txt) with the same options.
      if (!fs::exists(built)) {
        throw InputError("network file '" + built.string() + "' for network '" + n.name +
                         "' is missing; build the 'networks' target (cmake --build build)");
      }
      n.net_file = built;
    } else {
      n.net_file = buildNet(r, n.name, inputs, files, extra);
    }
  }
  n.net = std::make_shared<const NetFile>(readNetFile(n.net_file));
}

// The edges along the road and where x = 0 lies on them: the line the road
// frame follows, and each edge's arc length range on it.
struct ReferencePath {
  std::vector<Point2> line;
  std::vector<std::pair<double, double>> edge_arc;
  double origin_arc = 0.0;
};

ReferencePath readReferencePath(const YamlReader& r, const YAML::Node& root, Network& n) {
  n.reference_path = stringList(r, root["reference_path"], "reference_path", false);
  requireConnected(r, n, "reference_path", n.reference_path);
  std::vector<Point2> line;
  std::vector<std::pair<double, double>> edge_arc;  // arc length range of each path edge
  double arc = 0.0;
  for (const auto& id : n.reference_path) {
    const NetEdge& e = *n.net->edge(id);
    const double len = polylineLength(e.geometry);
    edge_arc.push_back({arc, arc + len});
    arc += len;
    line.insert(line.end(), e.geometry.begin(), e.geometry.end());
  }
  double origin_arc = 0.0;
  if (root["origin"].IsDefined()) {
    const YAML::Node o = root["origin"];
    r.checkKeys(o, "origin", {"edge", "offset_m"});
    if (!o["edge"].IsDefined()) r.fail("origin.edge", "is required");
    const std::string e = r.string(o["edge"], "origin.edge");
    const auto it = std::find(n.reference_path.begin(), n.reference_path.end(), e);
    if (it == n.reference_path.end()) {
      r.fail("origin.edge", "edge '" + e + "' is not on the reference path; allowed: " +
                                joinNames(n.reference_path));
    }
    origin_arc = edge_arc[static_cast<std::size_t>(it - n.reference_path.begin())].first +
                 r.optNumber(o, "origin", "offset_m", 0.0, -1e6, 1e6);
  }
  return {line, edge_arc, origin_arc};
}

// The road frame along the reference line, with distance as SUMO moves cars.
void buildRoadFrame(const YamlReader& r, const ReferencePath& path, Network& n) {
  const auto& line = path.line;
  const double origin_arc = path.origin_arc;
  try {
    auto frame = std::make_shared<RoadFrame>(line, origin_arc);
    // Distance along the road as SUMO moves cars: each path edge's lanes
    // are as long as the edge (its centre line), which on a curve differs
    // from the reference line's arc by the edge's factor. Straight edges
    // agree to SUMO's 1 cm rounding and keep x the arc length, exactly.
    std::vector<std::pair<double, double>> knots;
    bool scaled = false;
    for (const auto& id : n.reference_path) {
      const NetEdge& e = *n.net->edge(id);
      const NetLane* lane = nullptr;
      double best = 1e300;
      for (const NetLane& l : e.lanes) {
        if (l.shape.size() < 2) continue;
        double sum = 0.0;
        for (const auto& p : l.shape) sum += std::abs(frame->toRoad(p.x_m, p.y_m).y_m);
        if (sum / l.shape.size() < best) best = sum / l.shape.size(), lane = &l;
      }
      if (lane == nullptr) continue;
      double a = frame->toRoad(lane->shape.front().x_m, lane->shape.front().y_m).x_m;
      const double b = frame->toRoad(lane->shape.back().x_m, lane->shape.back().y_m).x_m;
      if (!(b > a) || !(lane->length_m > 0)) continue;
      // Only a bent edge is rescaled: on a straight one all lanes are equally
      // long and what differs (a few cm) is where junctions cut them.
      bool straight_edge = true;
      for (std::size_t k = 2; k < e.geometry.size(); ++k) {
        const double ux = e.geometry[k - 1].x_m - e.geometry[k - 2].x_m,
                     uy = e.geometry[k - 1].y_m - e.geometry[k - 2].y_m;
        const double vx = e.geometry[k].x_m - e.geometry[k - 1].x_m,
                     vy = e.geometry[k].y_m - e.geometry[k - 1].y_m;
        straight_edge = straight_edge && std::abs(ux * vy - uy * vx) <=
                                             1e-9 * std::hypot(ux, uy) * std::hypot(vx, vy);
      }
      const bool same = straight_edge || std::abs(lane->length_m - (b - a)) <= 0.015;
      const double factor = same ? 1.0 : lane->length_m / (b - a);
      scaled = scaled || !same;
      if (!knots.empty() && a <= knots.back().first) {
        // Edges that meet without a junction gap (or overlap by its
        // rounding): continue from the last knot.
        if (!(b > knots.back().first)) continue;
        a = knots.back().first;
      } else {
        knots.push_back({a, knots.empty() ? a : knots.back().second + (a - knots.back().first)});
      }
      knots.push_back({b, knots.back().second + (same ? b - a : (b - a) * factor)});
    }
    if (scaled) frame->setDistance(knots);
    n.frame = frame;
  } catch (const InputError& e) {
    r.fail("reference_path", std::string("its geometry is degenerate: ") + e.what());
  }
}

void readStudyArea(const YamlReader& r, const YAML::Node& root, Network& n) {
  const YAML::Node s = root["study_area"];
  r.checkKeys(s, "study_area", {"start_m", "end_m"});
  if (!s["start_m"].IsDefined() || !s["end_m"].IsDefined())
    r.fail("study_area", "needs start_m and end_m");
  const std::string range = " (the reference path runs from x = " + YamlReader::fmt(n.min_x_m) +
                            " to " + YamlReader::fmt(n.max_x_m) + " m in the road frame)";
  const auto along = [&](const char* key) {
    const double v = r.number(s[key], std::string("study_area.") + key, -1e9, 1e9);
    if (v < n.min_x_m || v > n.max_x_m) {
      r.fail(std::string("study_area.") + key,
             "value " + YamlReader::fmt(v) + " is off the reference path" + range);
    }
    return v;
  };
  n.study_start_m = along("start_m");
  n.study_end_m = along("end_m");
  if (n.study_end_m - n.study_start_m < 50.0) {
    r.fail("study_area", "end_m must be at least 50 m past start_m (got " +
                             YamlReader::fmt(n.study_start_m) + " .. " +
                             YamlReader::fmt(n.study_end_m) + ")");
  }
}

void readDepartSpeed(const YamlReader& r, const YAML::Node& root, Network& n) {
  n.mainline_depart_speed = "desired";
  if (root["mainline_depart_speed"].IsDefined()) {
    n.mainline_depart_speed = r.string(root["mainline_depart_speed"], "mainline_depart_speed");
    if (!validDepartSpeed(n.mainline_depart_speed)) {
      r.fail("mainline_depart_speed",
             "value '" + n.mainline_depart_speed +
                 "' is not a SUMO departSpeed; allowed: a speed in m/s (0 to 100), "
                 "desired, max, avg, random, speedLimit, last");
    }
  }
}

// Off-ramp shares of one demand: given for all of them and summing to 1, or
// for none (split equally).
void checkOffRampShares(const YamlReader& r, const YAML::Node& rs, Network& n) {
  for (const std::string key : {"mainline", "onramp"}) {
    int count = 0, given = 0;
    double sum = 0.0;
    for (std::size_t i = 0; i < rs.size(); ++i) {
      if (n.routes[i].demand != key || !n.routes[i].offramp) continue;
      ++count;
      given += rs[i]["share"].IsDefined() ? 1 : 0;
      sum += n.routes[i].share;
    }
    if (given != 0 && (given != count || std::abs(sum - 1.0) > 1e-9)) {
      r.fail("routes", "the shares of the " + key + " off-ramp routes must be given for all " +
                           std::to_string(count) + " of them and sum to 1 (got " +
                           YamlReader::fmt(sum) + ")");
    }
    for (auto& route : n.routes) {
      if (route.demand == key && route.offramp && given == 0) route.share = 1.0 / count;
    }
  }
}

// Routes, in the order their flows are written.
void readRoutes(const YamlReader& r, const YAML::Node& root, Network& n) {
  const YAML::Node rs = root["routes"];
  if (!rs.IsSequence() || rs.size() == 0) r.fail("routes", "must be a non-empty list of routes");
  std::set<std::string> ids;
  for (std::size_t i = 0; i < rs.size(); ++i) {
    const std::string f = "routes[" + std::to_string(i) + "]";
    const YAML::Node q = rs[i];
    r.checkKeys(q, f, {"id", "edges", "demand", "offramp", "share", "depart_speed"});
    if (!q["id"].IsDefined() || !q["edges"].IsDefined()) r.fail(f, "needs id and edges");
    RouteSpec route;
    route.id = r.string(q["id"], f + ".id");
    if (!validId(route.id)) r.fail(f + ".id", "value '" + route.id + "' must be " + kPlainNameRule);
    if (!ids.insert(route.id).second) r.fail(f + ".id", "route '" + route.id + "' is given twice");
    route.edges = stringList(r, q["edges"], f + ".edges", false);
    requireConnected(r, n, f + ".edges", route.edges);
    if (q["demand"].IsDefined())
      route.demand = r.choice(q["demand"], f + ".demand", {"mainline", "onramp"});
    if (q["offramp"].IsDefined()) {
      const std::string v = r.choice(q["offramp"], f + ".offramp", {"true", "false"});
      route.offramp = v == "true";
    }
    route.share = r.optNumber(q, f, "share", 1.0, 0.0, 1.0, true);
    if (q["share"].IsDefined() && !route.offramp)
      r.fail(f + ".share", "applies to off-ramp routes only");
    route.depart_speed = route.demand == "onramp" ? "desired" : n.mainline_depart_speed;
    if (q["depart_speed"].IsDefined()) {
      route.depart_speed = r.string(q["depart_speed"], f + ".depart_speed");
      if (!validDepartSpeed(route.depart_speed)) {
        r.fail(f + ".depart_speed",
               "value '" + route.depart_speed +
                   "' is not a SUMO departSpeed; allowed: a "
                   "speed in m/s (0 to 100), desired, max, avg, random, speedLimit, last");
      }
    }
    n.routes.push_back(route);
  }
  checkOffRampShares(r, rs, n);
  bool has_mainline = false;
  for (const auto& route : n.routes) {
    has_mainline = has_mainline || (route.demand == "mainline" && !route.offramp);
    n.has_onramp = n.has_onramp || route.demand == "onramp";
    n.has_offramp = n.has_offramp || route.offramp;
  }
  if (!has_mainline) r.fail("routes", "needs a mainline route that does not take an off-ramp");
}

// NGSIM lane numbers. Default: the order across the road, 1 for the lane
// whose left border is the road's left edge, counting right, and an edge
// whose leftmost lane starts k lane widths right of that edge starts at
// k + 1 (ramps). Then the descriptor's overrides.
void readNgsimLanes(const YamlReader& r, const YAML::Node& root, Network& n) {
  const auto leftBorder = [&](const NetLane& l, const Point2& p) {
    return n.frame->toRoad(p.x_m, p.y_m).y_m + l.width_m / 2;
  };
  double left_edge = -1e300;
  for (std::size_t i = 0; i < n.reference_path.size(); ++i) {
    const NetEdge& e = *n.net->edge(n.reference_path[i]);
    const NetLane& l = e.lanes.back();
    for (const auto& p : l.shape) left_edge = std::max(left_edge, leftBorder(l, p));
  }
  for (const auto& [id, e] : n.net->edges) {
    const NetLane& l = e.lanes.back();
    double nearest = 1e300;
    for (const auto& p : l.shape) {
      const double b = leftBorder(l, p);
      if (std::abs(left_edge - b) < std::abs(left_edge - nearest)) nearest = b;
    }
    const int k =
        l.width_m > 0 && nearest < 1e299
            ? std::max(0, static_cast<int>(std::floor((left_edge - nearest) / l.width_m + 0.5)))
            : 0;
    std::vector<int> ids(e.lanes.size());
    for (std::size_t j = 0; j < ids.size(); ++j)
      ids[j] = static_cast<int>(ids.size() - 1 - j) + 1 + k;
    n.ngsim_lanes[id] = ids;
  }
  if (root["ngsim_lanes"].IsDefined()) {
    const YAML::Node m = root["ngsim_lanes"];
    r.requireMap(m, "ngsim_lanes");
    for (const auto& kv : m) {
      const std::string edge = kv.first.Scalar();
      const std::string f = "ngsim_lanes." + edge;
      const NetEdge& e = requireEdge(r, n, f, edge);
      if (!kv.second.IsSequence() || kv.second.size() != e.lanes.size()) {
        r.fail(f, "must list one NGSIM Lane_ID per lane of edge '" + edge +
                      "', rightmost (SUMO index 0) first: " + std::to_string(e.lanes.size()) +
                      " numbers");
      }
      std::vector<int> ids;
      for (std::size_t j = 0; j < kv.second.size(); ++j) {
        ids.push_back(wholeNumber(r, kv.second[j], f + "[" + std::to_string(j) + "]", 1, 99));
      }
      n.ngsim_lanes[edge] = ids;
    }
  }
}

void readHovLanes(const YamlReader& r, const YAML::Node& root, Network& n) {
  if (root["hov_lanes"].IsDefined()) {
    const YAML::Node h = root["hov_lanes"];
    if (!h.IsSequence()) r.fail("hov_lanes", "must be a list of NGSIM Lane_IDs");
    for (std::size_t i = 0; i < h.size(); ++i) {
      const std::string f = "hov_lanes[" + std::to_string(i) + "]";
      const int id = wholeNumber(r, h[i], f, 1, 99);
      for (const auto& edge : n.reference_path) {
        const NetEdge& e = *n.net->edge(edge);
        const auto& ids = n.ngsim_lanes.at(edge);
        const auto it = std::find(ids.begin(), ids.end(), id);
        if (it == ids.end()) continue;
        const NetLane& l = e.lanes[static_cast<std::size_t>(it - ids.begin())];
        if (!l.allows("hov") || l.allows("passenger")) {
          r.fail(f, "lane " + std::to_string(id) + " is not HOV-only on edge '" + edge +
                        "': " + l.id + " in " + n.net_file.string() +
                        " must allow 'hov' and not 'passenger'");
        }
      }
      n.hov_lanes.push_back(id);
    }
    n.has_hov_lane = !n.hov_lanes.empty();
  }
}

// The mainline's lane count: the narrowest edge of the study area, unless given.
void readMainlineLanes(const YamlReader& r, const YAML::Node& root, const ReferencePath& path,
                       Network& n) {
  const auto& edge_arc = path.edge_arc;
  const double origin_arc = path.origin_arc;
  int lanes = 0;
  for (std::size_t i = 0; i < n.reference_path.size(); ++i) {
    const double a = edge_arc[i].first - origin_arc, b = edge_arc[i].second - origin_arc;
    if (std::max(a, n.study_start_m) < std::min(b, n.study_end_m)) {
      const int k = static_cast<int>(n.net->edge(n.reference_path[i])->lanes.size());
      lanes = lanes == 0 ? k : std::min(lanes, k);
    }
  }
  n.mainline_lanes = root["mainline_lanes"].IsDefined()
                         ? wholeNumber(r, root["mainline_lanes"], "mainline_lanes", 1, 30)
                         : std::max(1, lanes);
}

}  // namespace

int Network::ngsimLane(const std::string& edge_id, int lane_index) const {
  const auto it = ngsim_lanes.find(edge_id);
  if (it == ngsim_lanes.end() || lane_index < 0 ||
      lane_index >= static_cast<int>(it->second.size())) {
    return 0;
  }
  return it->second[lane_index];
}

Network loadNetwork(const fs::path& dir_in, bool catalogue) {
  const fs::path dir = fs::absolute(dir_in).lexically_normal();
  const fs::path desc = dir / kDescriptorName;
  if (!fs::is_directory(dir))
    throw InputError("network folder '" + dir.string() + "' does not exist");
  if (!fs::exists(desc)) {
    throw InputError("network folder '" + dir.string() + "' has no " + kDescriptorName +
                     " (the descriptor; see networks/README.md)");
  }
  const YAML::Node root = YamlReader::load(desc, "network descriptor");
  const YamlReader r(desc);
  if (!root.IsMap()) r.fail("(top level)", "a network descriptor must be a YAML mapping");
  r.checkKeys(root, "",
              {"name", "description", "sources", "net_file", "netconvert_options", "reference_path",
               "origin", "study_area", "routes", "bottleneck_edge", "hov_lanes", "mainline_lanes",
               "mainline_depart_speed", "global_time_epoch_ms", "ngsim_lanes"});
  for (const char* key : {"name", "reference_path", "study_area", "routes"}) {
    if (!root[key].IsDefined()) r.fail(key, "is required");
  }
  Network n;
  n.dir = dir;
  n.descriptor = desc;
  n.catalogue = catalogue;
  n.name = r.string(root["name"], "name");
  if (!validId(n.name) || n.name.size() > 40) {
    r.fail("name", "value '" + n.name + "' must be 1 to 40 " + kPlainNameRule);
  }
  if (catalogue && n.name != dir.filename().string()) {
    r.fail("name", "value '" + n.name + "' must equal the catalogue folder's name '" +
                       dir.filename().string() + "'");
  }
  if (root["description"].IsDefined()) n.description = r.string(root["description"], "description");

  readNet(r, root, dir, catalogue, n);
  const ReferencePath path = readReferencePath(r, root, n);
  buildRoadFrame(r, path, n);
  n.min_x_m = n.frame->startX();
  n.max_x_m = n.frame->endX();

  readStudyArea(r, root, n);
  readDepartSpeed(r, root, n);
  readRoutes(r, root, n);
  if (root["bottleneck_edge"].IsDefined()) {
    n.bottleneck_edge = r.string(root["bottleneck_edge"], "bottleneck_edge");
    requireEdge(r, n, "bottleneck_edge", n.bottleneck_edge);
  }

  readNgsimLanes(r, root, n);
  readHovLanes(r, root, n);
  readMainlineLanes(r, root, path, n);
  if (root["global_time_epoch_ms"].IsDefined()) {
    n.global_time_epoch_ms = static_cast<std::int64_t>(
        r.number(root["global_time_epoch_ms"], "global_time_epoch_ms", 0, 4102444800000.0));
  }
  return n;
}

const std::vector<std::string>& networkNames() {
  static const std::vector<std::string> kNames = [] {
    std::vector<std::string> names;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(catalogueDir(), ec)) {
      if (entry.is_directory() && fs::exists(entry.path() / kDescriptorName)) {
        names.push_back(entry.path().filename().string());
      }
    }
    std::sort(names.begin(), names.end());
    return names;
  }();
  return kNames;
}

bool isNetworkPath(const std::string& s) {
  return s.find('/') != std::string::npos || s == "." || s == "..";
}

const Network& network(const std::string& name_or_path, const fs::path& base) {
  static std::mutex mu;
  static std::map<std::string, std::unique_ptr<Network>> cache;
  bool catalogue = false;
  fs::path dir;
  if (isNetworkPath(name_or_path)) {
    dir = fs::path(name_or_path);
    if (dir.is_relative()) dir = (base.empty() ? fs::current_path() : fs::absolute(base)) / dir;
    dir = dir.lexically_normal();
    if (dir.filename().empty()) dir = dir.parent_path();
  } else {
    const auto& names = networkNames();
    if (std::find(names.begin(), names.end(), name_or_path) == names.end()) {
      throw InputError("unknown network '" + name_or_path + "'; allowed: " + joinNames(names) +
                       ", or the path of a network folder (./my-road, /data/weave)");
    }
    dir = catalogueDir() / name_or_path;
    catalogue = true;
  }
  const std::string key = (catalogue ? "catalogue:" : "path:") + dir.string();
  std::lock_guard<std::mutex> lock(mu);
  auto it = cache.find(key);
  if (it == cache.end()) {
    it = cache.emplace(key, std::make_unique<Network>(loadNetwork(dir, catalogue))).first;
  }
  return *it->second;
}

bool splitLaneId(const std::string& lane_id, std::string* edge, int* index) {
  const auto pos = lane_id.rfind('_');
  if (pos == std::string::npos || pos + 1 >= lane_id.size()) return false;
  int v = 0;
  for (std::size_t i = pos + 1; i < lane_id.size(); ++i) {
    if (lane_id[i] < '0' || lane_id[i] > '9') return false;
    v = v * 10 + (lane_id[i] - '0');
  }
  *edge = lane_id.substr(0, pos);
  *index = v;
  return true;
}

}  // namespace iaknn::sim
