#include "calib/band_plot.h"

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <spawn.h>
#include <sys/wait.h>
#include <vector>

extern char** environ;

namespace magstride::calib {

namespace {

namespace fs = std::filesystem;

// Debian's interpreter, where scripts/install-deps puts python3-matplotlib:
// a python3 first on PATH (a pyenv, a venv) usually lacks it.
constexpr char kPython[] = "/usr/bin/python3";
// plot_bands.py's exit status for "matplotlib cannot be imported".
constexpr int kScriptNoMatplotlib = 4;

std::string lower_extension(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

std::string format_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

bool write_bands_csv(const std::string& path, const SelectionResult& r, std::string& err) {
  std::string text = "model,lo_m,hi_m,n,outside_hull,rms_uT,rms_rel_pct,noise_floor_pct,truth_rms_rel_pct\n";
  for (const ModelScore& m : r.models)
    for (const BandStats& b : m.bands) {
      text += m.model + "," + format_number(b.lo_m) + "," + format_number(b.hi_m) + "," + std::to_string(b.n) + "," +
              std::to_string(b.outside_hull) + "," + format_number(b.rms_uT) + "," + format_number(b.rms_rel_pct) +
              "," + format_number(b.noise_floor_pct) + "," +
              (b.truth_rms_rel_pct >= 0 ? format_number(b.truth_rms_rel_pct) : std::string()) + "\n";
    }
  const std::string tmp = path + ".partial";
  FILE* f = std::fopen(tmp.c_str(), "w");
  if (!f) {
    err = tmp + ": cannot open (" + std::strerror(errno) + ")";
    return false;
  }
  bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  ok = std::fclose(f) == 0 && ok;
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    err = path + ": write failed";
    return false;
  }
  return true;
}

// The script's stdout goes to stderr: stdout may carry select's --json.
int run_script(const std::vector<std::string>& args, int* error) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, 2, 1);
  pid_t pid = 0;
  const int e = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (e != 0) {
    *error = e;
    return -1;
  }
  int st = 0;
  while (waitpid(pid, &st, 0) < 0)
    if (errno != EINTR) {
      *error = errno;
      return -1;
    }
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
}

}  // namespace

bool plot_format_ok(const std::string& plot_path) {
  const std::string e = lower_extension(plot_path);
  return e == ".svg" || e == ".png" || e == ".pdf";
}

std::string bands_csv_path(const std::string& plot_path) {
  fs::path p(plot_path);
  return (p.parent_path() / (p.stem().string() + "_bands.csv")).string();
}

bool plot_bands(const std::string& plot_path, const std::string& title, const SelectionResult& r, std::string& err) {
  const std::string csv = bands_csv_path(plot_path);
  if (!write_bands_csv(csv, r, err)) return false;
  const std::string script = std::string(MAGSTRIDE_SOURCE_DIR) + "/calib/plot_bands.py";
  if (!fs::exists(script)) {
    err = "the plotting script is not at " + script;
    return false;
  }
  const char* py_env = std::getenv("MAGSTRIDE_PYTHON");
  const std::string python = py_env && *py_env ? py_env : kPython;
  int spawn_error = 0;
  const int rc = run_script({python, script, csv, plot_path, "--title", title}, &spawn_error);
  if (rc == 0) return true;
  if (rc == kScriptNoMatplotlib)
    err = "no plot: matplotlib is missing (see above; the numbers are in " + csv + ")";
  else if (rc < 0)
    err = "cannot run " + python + " (" + std::strerror(spawn_error) +
          "): install Debian's python3 and python3-matplotlib (scripts/install-deps), or set MAGSTRIDE_PYTHON";
  else
    err = python + " " + script + " failed (exit status " + std::to_string(rc) + "); the numbers are in " + csv;
  return false;
}

}  // namespace magstride::calib
