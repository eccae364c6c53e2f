// magstride: the host program for the boots' CAN frames (decode, stats, log)
// and the bench calibration (calib). docs: host/README.md.
#include <cstdio>
#include <string>
#include <vector>

#include "calib/calib_main.h"
#include "common/protocol/can_protocol.h"
#include "firmware/app/nav_app.h"
#include "host/magstride/commands.h"

namespace magstride::cli {

CLI::Option* add_node_option(CLI::App& sub, std::vector<int>* nodes, const char* what) {
  return sub.add_option("--node", *nodes, what)
      ->allow_extra_args(false)
      ->check(CLI::Range(0, can::kNodeCount - 1))
      ->type_name("N");
}

// serve.cpp (declared here: one line beside its call, not a shared header edit).
void add_serve(CLI::App& app, int* status);
// feed.cpp (the same way).
void add_feed(CLI::App& app, int* status);

// retrace.cpp and view.cpp (docs/crew-view.md).
void add_retrace(CLI::App& app, int* status);
void add_view(CLI::App& app, int* status);

}  // namespace magstride::cli

int main(int argc, char** argv) {
  using namespace magstride;
  // calib keeps its own command line (and its --help): everything after the
  // word goes to it untouched.
  if (argc >= 2 && std::string(argv[1]) == "calib") {
    std::vector<char*> args;
    static char name[] = "magstride calib";
    args.push_back(name);
    for (int i = 2; i < argc; ++i) args.push_back(argv[i]);
    args.push_back(nullptr);
    return calib::calib_main(static_cast<int>(args.size()) - 1, args.data());
  }

  CLI::App app{
      "magstride: the host side of the boots' CAN protocol (common/protocol/can_protocol.h)\n"
      "and the bench calibration. `magstride COMMAND --help` for each command.\n"
      "Exit status of decode, stats and log: 0 clean, 1 E2E errors (any class but ok,\n"
      "kernel drops), 2 unreadable input or bad usage, 3 output could not be written.",
      "magstride"};
  char version[96];
  std::snprintf(version, sizeof version, "magstride %d.%d.%d (CAN protocol version %d)", kFirmwareMajor,
                kFirmwareMinor, kFirmwarePatch, can::kProtocolVersion);
  app.set_version_flag("--version", std::string(version));
  app.require_subcommand(1);
  int status = 0;
  cli::add_decode(app, &status);
  cli::add_stats(app, &status);
  cli::add_log(app, &status);
  // Listed for --help only: main() hands calib its arguments before parsing.
  app.add_subcommand("calib", "bench calibration of the magnet's field (magstride-calib; `magstride calib --help`)")
      ->prefix_command()
      ->allow_extras()
      ->set_help_flag();
  cli::add_synth(app, &status);
  cli::add_retrace(app, &status);
  cli::add_view(app, &status);
  cli::add_serve(app, &status);
  cli::add_feed(app, &status);
  cli::add_flash(app, &status);
  cli::add_sign(app, &status);
  cli::add_keygen(app, &status);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "magstride: %s\nRun 'magstride --help' (or 'magstride COMMAND --help').\n", e.what());
    return 2;
  }
  return status;
}
