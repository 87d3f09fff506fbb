#pragma once
// Validating reader for YAML config files: the one helper through which
// scenario and suite files are checked, so every message has the same shape
// ("FILE: field 'a.b': value 'x' ...; allowed: ...").
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <sstream>
#include <string>
#include <vector>

#include "core/error.h"

namespace iaknn {

inline std::string joinNames(const std::vector<std::string>& v) {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + v[i];
  return out;
}

// Walks a YAML document keeping the file and dotted field path, so that every
// error says where it is. The one place scenario fields are checked.
class YamlReader {
 public:
  explicit YamlReader(std::filesystem::path file) : file_(std::move(file)) {}

  const std::filesystem::path& file() const { return file_; }

  // Loads a file, turning syntax errors into InputError with line and column.
  static YAML::Node load(const std::filesystem::path& path, const std::string& what) {
    if (!std::filesystem::exists(path)) {
      throw InputError(what + " file '" + path.string() + "' does not exist");
    }
    YAML::Node root;
    try {
      root = YAML::LoadFile(path.string());
    } catch (const YAML::Exception& e) {
      throw syntaxError(path, e);
    }
    rejectDuplicateKeys(root, path, "");
    return root;
  }

  // The same for YAML text (a file's content recorded elsewhere); source
  // names it in messages.
  static YAML::Node loadText(const std::string& text, const std::filesystem::path& source) {
    YAML::Node root;
    try {
      root = YAML::Load(text);
    } catch (const YAML::Exception& e) {
      throw syntaxError(source, e);
    }
    rejectDuplicateKeys(root, source, "");
    return root;
  }

  static InputError syntaxError(const std::filesystem::path& path, const YAML::Exception& e) {
    return InputError(path.string() + ": not valid YAML at line " +
                      std::to_string(e.mark.line + 1) + ", column " +
                      std::to_string(e.mark.column + 1) + ": " + e.msg);
  }

  // yaml-cpp keeps both entries of a key given twice in one mapping and
  // lookups see the first: a second `seed:` would be ignored silently.
  static void rejectDuplicateKeys(const YAML::Node& n, const std::filesystem::path& path,
                                  const std::string& field) {
    if (n.IsSequence()) {
      for (std::size_t i = 0; i < n.size(); ++i) {
        rejectDuplicateKeys(n[i], path, field + "[" + std::to_string(i) + "]");
      }
      return;
    }
    if (!n.IsMap()) return;
    std::vector<std::pair<std::string, int>> seen;  // key, line
    for (const auto& kv : n) {
      const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : render(kv.first);
      const int line = kv.first.Mark().line + 1;
      for (const auto& [k, first_line] : seen) {
        if (k == key) {
          throw InputError(path.string() + ": field '" + sub(field, key) + "': key given twice in one mapping (lines " +
                           std::to_string(first_line) + " and " + std::to_string(line) +
                           "); a key may appear once");
        }
      }
      seen.emplace_back(key, line);
      rejectDuplicateKeys(kv.second, path, sub(field, key));
    }
  }

  static std::string render(const YAML::Node& n) {
    if (!n.IsDefined() || n.IsNull()) return "(empty)";
    if (n.IsScalar()) return "'" + n.Scalar() + "'";
    YAML::Emitter e;
    e << YAML::Flow << n;
    return e.c_str();
  }

  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw InputError(file_.string() + ": field '" + field + "': " + what);
  }

  void requireMap(const YAML::Node& n, const std::string& field) const {
    if (!n.IsMap()) fail(field, "value " + render(n) + " must be a mapping of keys to values");
  }

  void checkKeys(const YAML::Node& n, const std::string& field,
                 const std::vector<std::string>& allowed) const {
    requireMap(n, field);
    for (const auto& kv : n) {
      // A complex key ("? [a, b]: 1") or an empty one is no field name.
      if (!kv.first.IsScalar()) {
        fail(field.empty() ? "(top level)" : field,
             "key " + render(kv.first) + " is not a name; allowed keys here are: " + joinNames(allowed));
      }
      const std::string key = kv.first.Scalar();
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
        fail(sub(field, key), "unknown key; allowed keys here are: " + joinNames(allowed));
      }
    }
  }

  static std::string sub(const std::string& field, const std::string& key) {
    return field.empty() ? key : field + "." + key;
  }

  double number(const YAML::Node& n, const std::string& field, double lo, double hi,
                bool lo_open = false) const {
    double v = 0.0;
    const std::string range = (lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) + "]";
    if (!n.IsScalar()) fail(field, "value " + render(n) + " is not a number; allowed: " + range);
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(field, "value " + render(n) + " is not a number; allowed: " + range);
    }
    if (!std::isfinite(v) || v < lo || v > hi || (lo_open && v == lo)) {
      fail(field, "value " + render(n) + " is out of range; allowed: " + range);
    }
    return v;
  }

  double optNumber(const YAML::Node& parent, const std::string& field, const std::string& key,
                   double def, double lo, double hi, bool lo_open = false) const {
    const YAML::Node n = parent[key];
    return n.IsDefined() ? number(n, sub(field, key), lo, hi, lo_open) : def;
  }

  std::string string(const YAML::Node& n, const std::string& field) const {
    if (!n.IsScalar()) fail(field, "value " + render(n) + " must be a string");
    return n.Scalar();
  }

  std::string choice(const YAML::Node& n, const std::string& field,
                     const std::vector<std::string>& allowed) const {
    const std::string v = string(n, field);
    if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
      fail(field, "value '" + v + "' is not allowed; allowed values: " + joinNames(allowed));
    }
    return v;
  }

  static std::string fmt(double v) {
    std::ostringstream o;
    o << std::setprecision(15) << v;  // 4294967295, not 4.29497e+09
    return o.str();
  }

 private:
  std::filesystem::path file_;
};

}  // namespace iaknn
