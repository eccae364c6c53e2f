#include "tools/common/params_file.h"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <stdexcept>

namespace magstride {

namespace {
std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}
}  // namespace

bool ParamsFile::load(const std::string& path, std::string& error) {
  path_ = path;
  values_.clear();
  std::ifstream f(path);
  if (!f) {
    error = path + ": cannot open parameter file";
    return false;
  }
  std::string line;
  int n = 0;
  while (std::getline(f, line)) {
    ++n;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    line = trim(line);
    if (line.empty()) continue;
    const auto eq = line.find('=');
    if (eq == std::string::npos) {
      error = path + ":" + std::to_string(n) + ": expected 'key = value'";
      return false;
    }
    const std::string key = trim(line.substr(0, eq));
    const std::string value = trim(line.substr(eq + 1));
    if (key.empty() || value.empty()) {
      error = path + ":" + std::to_string(n) + ": empty key or value";
      return false;
    }
    values_[key] = value;
  }
  return true;
}

double ParamsFile::number(const std::string& key) const {
  const auto it = values_.find(key);
  if (it == values_.end()) throw std::runtime_error(path_ + ": missing parameter '" + key + "'");
  char* end = nullptr;
  const double v = std::strtod(it->second.c_str(), &end);
  if (*end != '\0' || !std::isfinite(v))
    throw std::runtime_error(path_ + ": parameter '" + key + "' is not a number: " + it->second);
  return v;
}

std::string ParamsFile::text(const std::string& key) const {
  const auto it = values_.find(key);
  if (it == values_.end()) throw std::runtime_error(path_ + ": missing parameter '" + key + "'");
  return it->second;
}

}  // namespace magstride
