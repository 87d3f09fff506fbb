#include "sim/net_file.h"

#include <expat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <sstream>

#include "core/error.h"

namespace iaknn::sim {
namespace {

std::vector<std::string> words(const char* s) {
  std::vector<std::string> out;
  std::istringstream in(s ? s : "");
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

struct Parser {
  std::filesystem::path path;
  NetFile net;
  std::map<std::string, Point2> junctions;
  NetEdge* edge = nullptr;  // open <edge>, or null inside an internal one
  std::string error;
  XML_Parser xml = nullptr;

  const char* attr(const char** a, const char* name) const {
    for (int i = 0; a[i]; i += 2) {
      if (std::strcmp(a[i], name) == 0) return a[i + 1];
    }
    return nullptr;
  }
  void fail(const std::string& what) {
    if (error.empty()) {
      error =
          path.string() + ": line " + std::to_string(XML_GetCurrentLineNumber(xml)) + ": " + what;
    }
    XML_StopParser(xml, XML_FALSE);
  }
  double number(const char* s, const std::string& what) {
    char* end = nullptr;
    errno = 0;
    const double v = s ? std::strtod(s, &end) : 0.0;
    if (!s || end == s || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
      fail(what + " '" + (s ? s : "") + "' is not a number");
      return 0.0;
    }
    return v;
  }
  std::vector<Point2> shape(const char* s, const std::string& what) {
    std::vector<Point2> pts;
    for (const std::string& w : words(s)) {
      const auto comma = w.find(',');
      if (comma == std::string::npos) {
        fail(what + ": point '" + w + "' is not x,y");
        return pts;
      }
      const std::string xs = w.substr(0, comma);
      std::string ys = w.substr(comma + 1);
      if (const auto c2 = ys.find(','); c2 != std::string::npos) ys = ys.substr(0, c2);  // x,y,z
      pts.push_back({number(xs.c_str(), what), number(ys.c_str(), what)});
    }
    return pts;
  }

  void start(const char* name, const char** a) {
    if (std::strcmp(name, "edge") == 0) {
      edge = nullptr;
      const char* id = attr(a, "id");
      const char* fn = attr(a, "function");
      if (!id) return fail("<edge> without an id");
      if (fn && std::strcmp(fn, "normal") != 0) return;  // internal, crossing, walkingarea
      NetEdge e;
      e.id = id;
      e.from = attr(a, "from") ? attr(a, "from") : "";
      e.to = attr(a, "to") ? attr(a, "to") : "";
      if (const char* st = attr(a, "spreadType")) e.spread_type = st;
      if (const char* sh = attr(a, "shape")) {
        e.geometry = shape(sh, "edge '" + std::string(id) + "' shape");
      }
      if (!net.edges.emplace(e.id, std::move(e)).second)
        return fail("edge '" + std::string(id) + "' given twice");
      edge = &net.edges.at(id);
    } else if (std::strcmp(name, "lane") == 0 && edge != nullptr) {
      NetLane l;
      const char* id = attr(a, "id");
      if (!id) return fail("<lane> without an id in edge '" + edge->id + "'");
      l.id = id;
      l.index = static_cast<int>(number(attr(a, "index"), "lane '" + l.id + "' index"));
      if (const char* w = attr(a, "width")) l.width_m = number(w, "lane '" + l.id + "' width");
      l.length_m = number(attr(a, "length"), "lane '" + l.id + "' length");
      l.shape = shape(attr(a, "shape"), "lane '" + l.id + "' shape");
      l.allow = words(attr(a, "allow"));
      l.disallow = words(attr(a, "disallow"));
      edge->lanes.push_back(std::move(l));
    } else if (std::strcmp(name, "junction") == 0) {
      const char* id = attr(a, "id");
      if (id && attr(a, "x") && attr(a, "y")) {
        junctions[id] = {number(attr(a, "x"), "junction x"), number(attr(a, "y"), "junction y")};
      }
    } else if (std::strcmp(name, "connection") == 0) {
      const char* from = attr(a, "from");
      const char* to = attr(a, "to");
      if (from && to && from[0] != ':' && to[0] != ':') net.connections.insert({from, to});
    }
  }
  void end(const char* name) {
    if (std::strcmp(name, "edge") == 0) edge = nullptr;
  }
};

}  // namespace

bool NetLane::allows(const std::string& vclass) const {
  if (!allow.empty()) {
    return std::find(allow.begin(), allow.end(), vclass) != allow.end() ||
           std::find(allow.begin(), allow.end(), "all") != allow.end();
  }
  return std::find(disallow.begin(), disallow.end(), vclass) == disallow.end() &&
         std::find(disallow.begin(), disallow.end(), "all") == disallow.end();
}

NetFile readNetFile(const std::filesystem::path& path) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!f) {
    throw InputError("network file '" + path.string() + "' cannot be read (" +
                     (std::filesystem::exists(path) ? std::strerror(errno) : "it does not exist") +
                     ")");
  }
  Parser p;
  p.path = path;
  p.net.path = path;
  std::unique_ptr<XML_ParserStruct, void (*)(XML_Parser)> xml(XML_ParserCreate(nullptr),
                                                              &XML_ParserFree);
  p.xml = xml.get();
  XML_SetUserData(p.xml, &p);
  XML_SetElementHandler(
      p.xml, [](void* u, const char* n, const char** a) { static_cast<Parser*>(u)->start(n, a); },
      [](void* u, const char* n) { static_cast<Parser*>(u)->end(n); });
  char buf[1 << 16];
  for (;;) {
    const std::size_t n = std::fread(buf, 1, sizeof buf, f.get());
    const bool last = n < sizeof buf;
    if (XML_Parse(p.xml, buf, static_cast<int>(n), last) == XML_STATUS_ERROR) {
      if (!p.error.empty()) throw InputError(p.error);
      throw InputError(path.string() + ": not a valid XML file at line " +
                       std::to_string(XML_GetCurrentLineNumber(p.xml)) + ": " +
                       XML_ErrorString(XML_GetErrorCode(p.xml)));
    }
    if (last) break;
  }
  if (!p.error.empty()) throw InputError(p.error);
  if (p.net.edges.empty()) throw InputError(path.string() + ": no edges; is this a SUMO .net.xml?");
  for (auto& [id, e] : p.net.edges) {
    std::sort(e.lanes.begin(), e.lanes.end(),
              [](const NetLane& a, const NetLane& b) { return a.index < b.index; });
    if (e.lanes.empty()) throw InputError(path.string() + ": edge '" + id + "' has no lanes");
    for (std::size_t i = 0; i < e.lanes.size(); ++i) {
      if (e.lanes[i].index != static_cast<int>(i)) {
        throw InputError(path.string() + ": edge '" + id + "': lane indices are not 0.." +
                         std::to_string(e.lanes.size() - 1));
      }
    }
    if (e.geometry.empty()) {
      const auto a = p.junctions.find(e.from), b = p.junctions.find(e.to);
      if (a == p.junctions.end() || b == p.junctions.end()) {
        throw InputError(path.string() + ": edge '" + id + "' has no shape and its junctions '" +
                         e.from + "', '" + e.to + "' are not in the file");
      }
      e.geometry = {a->second, b->second};
    }
  }
  return p.net;
}

}  // namespace iaknn::sim
