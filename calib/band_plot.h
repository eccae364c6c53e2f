// The plot of `magstride-calib select --plot FILE`: the cross-validated
// error per distance band, one line per model, drawn by calib/plot_bands.py
// with matplotlib from a CSV written beside the plot.
#pragma once

#include <string>

#include "calib/model_selection.h"

namespace magstride::calib {

// True for the formats the script draws: .svg, .png, .pdf.
bool plot_format_ok(const std::string& plot_path);

// FILE.svg -> FILE_bands.csv: the numbers the plot is drawn from, kept.
std::string bands_csv_path(const std::string& plot_path);

// Writes the bands CSV (atomically), then runs the script on it. False with
// `err` set if either fails (the script itself says what to install when
// matplotlib is missing).
bool plot_bands(const std::string& plot_path, const std::string& title, const SelectionResult& r, std::string& err);

}  // namespace magstride::calib
