// The subcommands of `magstride`, one file each; main.cpp wires them up.
#pragma once

#include <CLI/CLI.hpp>

namespace magstride::cli {

// Each adds its subcommand to app; when it is chosen its callback runs the
// command and stores the exit status in *status.
void add_decode(CLI::App& app, int* status);
void add_stats(CLI::App& app, int* status);
void add_log(CLI::App& app, int* status);
void add_synth(CLI::App& app, int* status);
// flash.cpp and flash_sign.cpp: field flashing (common/protocol/boot_client.h).
void add_flash(CLI::App& app, int* status);
void add_sign(CLI::App& app, int* status);
void add_keygen(CLI::App& app, int* status);

// --node N, repeatable, one value each (so `--node 3 a.log` keeps a.log).
CLI::Option* add_node_option(CLI::App& sub, std::vector<int>* nodes, const char* what);

}  // namespace magstride::cli
