// "key = value  # comment" parameter files: the simulator's sensor models
// (tools/params/*.params) and the evaluation's per-sensor settings
// (tools/params/nav/*.nav) are written in this form.
#pragma once

#include <map>
#include <string>

namespace magstride {

class ParamsFile {
 public:
  // Returns false and sets `error` ("FILE:LINE: ...") on a malformed file.
  bool load(const std::string& path, std::string& error);
  double number(const std::string& key) const;  // missing key: throws
  std::string text(const std::string& key) const;
  bool has(const std::string& key) const { return values_.count(key) != 0; }
  const std::map<std::string, std::string>& values() const { return values_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::map<std::string, std::string> values_;
};

}  // namespace magstride
