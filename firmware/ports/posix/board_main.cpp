// magstride-board-posix: the boot's board around the posix bootloader. It
// models the MCU's two control pins, RESET and BOOT select, on two simulated
// GPIO lines (gpio-sim's sysfs `value` files), which `magstride flash` drives
// through libgpiod as it would a real boot's:
// - while RESET is asserted the MCU runs nothing: the child (the bootloader
//   process) is SIGKILLed, with its whole process group, the moment RESET
//   asserts; a reset is a power cut to software, it gets no chance to tidy up;
// - when RESET is released (and at power-on, if it is released then) the
//   child starts, with `--boot-select` added when BOOT is asserted at that
//   moment (the pin the bootloader samples out of reset): at the end of
//   COMMAND, or before its first `--` (what follows is the application's);
// - a child that exits on its own stays down until the next reset (an MCU
//   that halted does not restart itself).
// The lines are polled: pread on an open fd each poll (sysfs regenerates the
// attribute on a read at offset 0). A pulse shorter than the poll period can
// be missed; --poll-us defaults to 500 us, far below any reset pulse.
// A poll can also come late (a busy or emulated CPU), so the edge log gives
// each edge its window: after the previous poll began, by this one's end.
// This is a host process (the posix port's harness), not firmware: it uses
// exceptions through CLI11 and the heap freely.
#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

namespace {

constexpr const char* kProg = "magstride-board-posix";

struct BoardOptions {
  std::string reset_path, boot_path, edge_log;
  bool active_low = false;
  long poll_us = 500;
  std::vector<std::string> command;
};

volatile std::sig_atomic_t g_stop = 0;
void on_stop(int) { g_stop = 1; }
pid_t g_child_group = 0;  // the running child's process group, for die()

// A board that stops takes its MCU's software with it (the child's own
// PR_SET_PDEATHSIG would not reach a shell's children).
[[noreturn]] void die(const std::string& m, int code) {
  std::fprintf(stderr, "%s: %s\n", kProg, m.c_str());
  if (g_child_group > 0) kill(-g_child_group, SIGKILL);
  std::exit(code);
}

BoardOptions parse_options(int argc, char** argv) {
  CLI::App app{
      "The posix boot's board: models the MCU's RESET and BOOT select pins on two\n"
      "GPIO lines (e.g. gpio-sim's sysfs value files) and runs COMMAND (the\n"
      "bootloader process) as the MCU would: killed while RESET is asserted,\n"
      "started when it is released, with --boot-select added (at the end, or\n"
      "before COMMAND's own first --) when BOOT is asserted at that moment; a\n"
      "COMMAND that exits stays down until the next reset. SIGTERM or SIGINT:\n"
      "kills COMMAND, exits 0. Exit 2: bad usage or a line's file cannot be\n"
      "opened; 1: a line's file cannot be read.",
      kProg};
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.get_formatter()->column_width(20);
  BoardOptions o;
  app.add_option("--reset", o.reset_path,
                 "RESET's value file, e.g. /sys/devices/platform/\n"
                 "gpio-sim.0/gpiochip0/sim_gpio0/value")
      ->type_name("PATH")
      ->required();
  app.add_option("--boot", o.boot_path, "BOOT select's value file")->type_name("PATH")->required();
  app.add_flag("--active-low", o.active_low, "a line is asserted when it reads 0 (default: 1)");
  app.add_option("--edge-log", o.edge_log,
                 "one line per edge seen: `t_ms line value after_ms`\n"
                 "(ms since start, 0.1 ms steps: the poll that saw it\n"
                 "ended at t_ms; RESET or BOOT; the level read, 0 or 1;\n"
                 "the previous poll began at after_ms, so the edge came\n"
                 "in (after_ms, t_ms]), flushed per line")
      ->type_name("FILE");
  app.add_option("--poll-us", o.poll_us, "poll period in microseconds (default 500)")
      ->type_name("N")
      ->check(CLI::Range(10L, 1000000L));
  app.add_option("COMMAND", o.command,
                 "after --: the bootloader process and its arguments\n"
                 "(--boot-select goes last, or before a second --)")
      ->type_name("")
      ->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    std::exit(app.exit(e) == 0 ? 0 : 2);
  }
  return o;
}

double now_ms() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) / 1e6;
}

// One control pin: its value file, held open.
struct Line {
  const char* name;
  const char* option;
  std::string path;
  int fd = -1;
  int level = -1;  // last level read, 0 or 1
};

void open_line(Line& l) {
  l.fd = open(l.path.c_str(), O_RDONLY | O_CLOEXEC);
  if (l.fd < 0)
    die(std::string(l.option) + " " + l.path + " (" + l.name + "'s value): cannot open: " + std::strerror(errno), 2);
}

// The level the file shows now: "0\n" or "1\n". An empty read keeps the
// last level: sysfs never gives one, but a plain file being rewritten
// (`echo 1 > FILE`, for a test on the host) is empty for a moment.
int read_level(const Line& l) {
  char buf[16];
  ssize_t n = pread(l.fd, buf, sizeof buf, 0);
  if (n < 0) die(std::string(l.name) + " " + l.path + ": cannot read: " + std::strerror(errno), 1);
  if (n == 0 && l.level >= 0) return l.level;
  if (n < 1 || (buf[0] != '0' && buf[0] != '1'))
    die(std::string(l.name) + " " + l.path + ": expected 0 or 1, read " + std::to_string(n) + " bytes '" +
            std::string(buf, size_t(n > 0 ? n : 0)) + "'", 1);
  return buf[0] - '0';
}

class Board {
 public:
  explicit Board(BoardOptions o) : o_(std::move(o)) {
    open_line(reset_);
    open_line(boot_);
    if (!o_.edge_log.empty()) {
      edges_ = std::fopen(o_.edge_log.c_str(), "we");
      if (!edges_) die("--edge-log " + o_.edge_log + ": cannot create: " + std::strerror(errno), 2);
    }
    t0_ms_ = now_ms();
  }

  int run() {
    previous_poll_ms_ = since_start_ms();
    reset_.level = read_level(reset_);
    boot_.level = read_level(boot_);
    note("power on: RESET " + std::to_string(reset_.level) + " (" + state(reset_) + "), BOOT " +
         std::to_string(boot_.level) + " (" + state(boot_) + ")" + (o_.active_low ? ", active low" : ""));
    if (!asserted(reset_)) start_child();
    const timespec period{o_.poll_us / 1000000, (o_.poll_us % 1000000) * 1000};
    while (!g_stop) {
      poll_once();
      nanosleep(&period, nullptr);  // EINTR on a signal: the loop checks g_stop
    }
    note("signal: stopping");
    kill_child();
    if (edges_) std::fclose(edges_);
    return 0;
  }

 private:
  bool asserted(const Line& l) const { return (l.level == 1) != o_.active_low; }
  std::string state(const Line& l) const { return asserted(l) ? "asserted" : "released"; }
  double since_start_ms() const { return now_ms() - t0_ms_; }
  long t_ms() const { return long(since_start_ms()); }

  void note(const std::string& m) {
    std::fprintf(stderr, "%s: %ld ms: %s\n", kProg, t_ms(), m.c_str());
    std::fflush(stderr);
  }

  void edge(const Line& l, double seen_ms) {
    if (!edges_) return;
    std::fprintf(edges_, "%.1f %s %d %.1f\n", seen_ms, l.name, l.level, previous_poll_ms_);
    std::fflush(edges_);
  }

  // Both lines are read before either is acted on: a release of RESET
  // samples BOOT as it is in the same poll.
  void poll_once() {
    const double began_ms = since_start_ms();
    const int reset_level = read_level(reset_), boot_level = read_level(boot_);
    const double read_ms = since_start_ms();
    if (boot_level != boot_.level) {
      boot_.level = boot_level;
      edge(boot_, read_ms);
      note("BOOT " + state(boot_));
    }
    if (reset_level != reset_.level) {
      reset_.level = reset_level;
      edge(reset_, read_ms);
      note("RESET " + state(reset_));
      if (asserted(reset_)) {
        kill_child();
      } else {
        start_child();
      }
    }
    reap_child();
    previous_poll_ms_ = began_ms;
  }

  void start_child() {
    std::vector<std::string> args = o_.command;
    if (asserted(boot_)) {
      // An option of COMMAND's own: before its first "--" (magstride-boot-
      // posix passes what follows to the application), else at the end.
      auto dashes = std::find(args.begin() + 1, args.end(), std::string("--"));
      args.insert(dashes, "--boot-select");
    }
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(&a[0]);
    argv.push_back(nullptr);
    std::string line;
    for (const auto& a : args) line += (line.empty() ? "" : " ") + shell_quoted(a);
    const pid_t board = getpid();
    const pid_t pid = fork();
    if (pid < 0) die(std::string("fork: ") + std::strerror(errno), 1);
    if (pid == 0) {
      // Its own process group (a power cut kills a shell's children too),
      // and it dies with the board (also if the board died before prctl).
      setpgid(0, 0);
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (getppid() != board) _exit(1);
      signal(SIGTERM, SIG_DFL);
      signal(SIGINT, SIG_DFL);
      execvp(argv[0], argv.data());
      std::fprintf(stderr, "%s: cannot run %s: %s\n", kProg, argv[0], std::strerror(errno));
      _exit(127);
    }
    setpgid(pid, pid);  // also here: no race with a kill right after the fork
    child_ = g_child_group = pid;
    note("started pid " + std::to_string(pid) + ": " + line);
  }

  void kill_child() {
    if (child_ <= 0) return;
    kill(-child_, SIGKILL);
    kill(child_, SIGKILL);
    int status = 0;
    while (waitpid(child_, &status, 0) < 0 && errno == EINTR) {
    }
    note("killed pid " + std::to_string(child_) + " (" + describe(status) + ")");
    child_ = g_child_group = 0;
  }

  void reap_child() {
    if (child_ <= 0) return;
    int status = 0;
    if (waitpid(child_, &status, WNOHANG) != child_) return;
    note("pid " + std::to_string(child_) + " ended on its own (" + describe(status) +
         "); not restarted until the next reset");
    kill(-child_, SIGKILL);  // what it left behind in its group goes with it
    child_ = g_child_group = 0;
  }

  // For the log: an argument as a shell would need it written.
  static std::string shell_quoted(const std::string& a) {
    static const char* kPlain = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_./=:,+@%";
    if (!a.empty() && a.find_first_not_of(kPlain) == std::string::npos) return a;
    std::string q = "'";
    for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  }

  static std::string describe(int status) {
    if (WIFEXITED(status)) return "exit " + std::to_string(WEXITSTATUS(status));
    if (WIFSIGNALED(status)) return std::string("signal ") + strsignal(WTERMSIG(status));
    return "status " + std::to_string(status);
  }

  BoardOptions o_;
  Line reset_{"RESET", "--reset", o_.reset_path}, boot_{"BOOT", "--boot", o_.boot_path};
  std::FILE* edges_ = nullptr;
  double t0_ms_ = 0;
  double previous_poll_ms_ = 0;  // since start: when the last poll began
  pid_t child_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  BoardOptions o = parse_options(argc, argv);
  struct sigaction sa {};
  sa.sa_handler = on_stop;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  Board board(std::move(o));
  return board.run();
}
