#pragma once
// Names and text that end up in file names, SUMO's XML files and generated
// scripts: one rule for each, so no caller forgets to check or escape.
#include <string>
#include <string_view>

namespace iaknn {

// A name that is safe as a file name, an XML attribute and a shell word:
// 1 to 64 letters, digits, '_', '-' or '.', not starting with '.' or '-'
// (no '/', so it can never leave the directory it names a file in).
inline bool isPlainName(std::string_view s) {
  if (s.empty() || s.size() > 64 || s.front() == '.' || s.front() == '-') return false;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) return false;
  }
  return true;
}
inline const char* kPlainNameRule =
    "letters, digits, '_', '-' or '.', not starting with '.' or '-'";

// Text as an XML attribute value or element content.
inline std::string xmlEscape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// Text inside an XML comment, which may not hold "--" (nor end in '-').
inline std::string xmlCommentText(std::string_view s) {
  std::string out;
  for (char c : s) {
    if (c == '-' && !out.empty() && out.back() == '-') out += ' ';
    out += c;
  }
  if (!out.empty() && out.back() == '-') out += ' ';
  return out;
}

}  // namespace iaknn
