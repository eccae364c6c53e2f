// magstride-calib: bench calibration of the boot magnet's field.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "calib/band_plot.h"
#include "calib/bench_data.h"
#include "calib/calib_main.h"
#include "calib/dipole_fit.h"
#include "calib/export.h"
#include "calib/field_triangulation.h"
#include "calib/model_selection.h"
#include "common/field/tabulated_field.h"
#include "host/recording/recording.h"

using namespace magstride;
using namespace magstride::calib;
using nlohmann::json;

namespace {

[[noreturn]] void die(const std::string& msg, int code = 2) {
  std::fprintf(stderr, "magstride-calib: %s\n", msg.c_str());
  std::exit(code);
}

struct Args {
  std::string command, input, output, plot, write_queries, write_results, grid_text;
  FitOptions fit;
  BenchReadOptions read;
  SelectionOptions sel;
  GridSpec grid;
  uint32_t id = 0;
  int queries = 100000;
  bool raw = false, json_out = false, quiet = false, no_grid = false, no_soft_iron = false;
  bool grid_explicit = false;
};

const char* kDescription = R"(Bench calibration of the boot magnet's field (docs/calibration.md).

commands:
  fit BENCH.csv      Ceres fit of N dipoles + offset (+ soft iron); parameters
                     with 1-sigma uncertainties
  select BENCH.csv   k-fold cross-validated error per distance band of every
                     model (dipoleN, tri, tri_r3, blob); names the best
  export BENCH.csv -o BLOB
                     fit, resample the residual grid, write the firmware blob
                     (atomically: never a partial blob on disk)
  dump BLOB          the blob, human-readable (validates version and CRC)
  interp BENCH.csv   triangulation timing for tools/bench-calib: build,
                     export, and interpolation of random queries
)";

// The old parser's rule for numbers, kept: CLI11 alone would take "nan" and "inf".
const CLI::Validator kFinite(
    [](std::string& v) {
      char* end = nullptr;
      const double x = std::strtod(v.c_str(), &end);
      return v.empty() || *end || !std::isfinite(x) ? v + " is not a finite number" : std::string();
    },
    "");

// Every option is accepted with every command (those a command does not use
// are ignored), as the groups in --help say where each applies.
void add_options(CLI::App& app, Args& a) {
  app.add_option("command", a.command, "fit, select, export, dump or interp")->type_name("COMMAND");
  app.add_option("input", a.input, "the bench session (BENCH.csv), or the blob for dump")->type_name("FILE");
  const std::string common = "common options", select = "select", exp = "export", interp = "interp";
  app.get_help_ptr()->description("this text")->group(common);
  app.add_option("--dipoles", a.fit.dipoles, "dipoles in the fitted model (fit, export; default 1)")
      ->type_name("N")->check(CLI::Range(1, FieldCalibration::kMaxDipoles))->group(common);
  app.add_flag("--no-soft-iron", a.no_soft_iron, "do not fit the bench sensor's soft iron")->group(common);
  app.add_option("--sigma-noise-uT", a.fit.sigma_noise_uT, "per-reading noise (default 0.61, LIS3MDL UHP)")
      ->type_name("S")->check(kFinite)->group(common);
  app.add_option("--sigma-pos-m", a.fit.sigma_pos_m, "rig position error (default 2e-4)")
      ->type_name("S")->check(kFinite)->group(common);
  app.add_option("--full-scale-uT", a.read.full_scale_uT,
                 "readings at or above 99.5% of this are saturated (default 1600)")
      ->type_name("F")->check(kFinite)->group(common);
  app.add_flag("--json", a.json_out, "machine-readable output on stdout")->group(common);
  app.add_flag("--quiet", a.quiet, "no progress on stderr")->group(common);
  app.add_option("--folds", a.sel.folds, "folds of the cross-validation (default 5)")->type_name("K")->group(select);
  app.add_option("--seed", a.sel.seed, "the folds' (and interp's queries') random seed (default 1)")
      ->type_name("S")->group(select);
  app.add_option("--counts", a.sel.dipole_counts, "dipole counts of the dipoleN models (default 1,2,3)")
      ->type_name("LIST")->delimiter(',')->allow_extra_args(false)->group(select);
  app.add_option("--plot", a.plot,
                 "error per band, one line per model (matplotlib; .svg, .png\n"
                 "or .pdf; the numbers beside it in FILE_bands.csv)")
      ->type_name("FILE")->group(select);
  app.add_option("-o,--output", a.output, "output blob (interp: also time the export of a blob to FILE)")
      ->type_name("FILE")->group(exp);
  app.add_option("--grid", a.grid_text,
                 "always tabulate the residual on this grid (12x19x20 by\n"
                 "default); --no-grid: dipoles only. Without either, the\n"
                 "grid is kept only if 5-fold cross-validation shows that\n"
                 "it lowers the 10-40 cm error (it does not when the\n"
                 "dipoles already fit within the bench's noise)")
      ->type_name("RxTxP")->group(exp);
  app.add_flag("--no-grid", a.no_grid, "dipoles only, no residual grid")->group(exp);
  app.add_option("--r-min", a.grid.r_min_m, "the grid's inner radius (default 0.05)")
      ->type_name("M")->check(kFinite)->group(exp);
  app.add_option("--r-max", a.grid.r_max_m, "the grid's outer radius (default 0.60)")
      ->type_name("M")->check(kFinite)->group(exp);
  app.add_option("--id", a.id, "calibration id written into the blob (default 0)")->type_name("N")->group(exp);
  app.add_option("--queries", a.queries, "random queries in the points' shell (default 100000)")
      ->type_name("N")->check(CLI::PositiveNumber)->group(interp);
  app.add_flag("--raw", a.raw, "interpolate the raw field (as scipy would), not |p|^3 B")->group(interp);
  app.add_option("--write-queries", a.write_queries, "write the queries (x_m,y_m,z_m) for an external check")
      ->type_name("F")->group(interp);
  app.add_option("--write-results", a.write_results,
                 "write the interpolated values (bx_uT,by_uT,bz_uT; NaN outside)")
      ->type_name("F")->group(interp);
}

bool same_file(const std::string& a, const std::string& b) {
  std::error_code ec;
  return std::filesystem::equivalent(a, b, ec);
}

// Exits with 0 after --help, 2 on bad usage.
Args parse(int argc, char** argv) {
  CLI::App app{kDescription, "magstride-calib"};
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.get_formatter()->column_width(22);
  app.get_formatter()->label("Usage", "usage");
  Args a;
  add_options(app, a);
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help
    std::exit(app.exit(e));
  } catch (const CLI::ParseError& e) {
    die(std::string(e.what()) + " (see --help)");
  }
  if (a.command.empty()) die("no command; see --help");
  if (!a.grid_text.empty()) {
    if (std::sscanf(a.grid_text.c_str(), "%dx%dx%d", &a.grid.n_r, &a.grid.n_theta, &a.grid.n_phi) != 3)
      die("--grid wants RxTxP, e.g. 12x19x20");
    a.grid_explicit = true;
  }
  if (a.no_grid) {
    a.grid.enabled = false;
    a.grid_explicit = true;
  }
  if (!a.plot.empty() && !plot_format_ok(a.plot))
    die("--plot " + a.plot + ": the format comes from the extension: .svg, .png or .pdf");
  if (!a.plot.empty() && same_file(bands_csv_path(a.plot), a.input))
    die("--plot " + a.plot + ": its numbers would go to " + bands_csv_path(a.plot) + ", the input");
  if (a.no_soft_iron) a.fit.soft_iron = false;
  // The per-point rig term of the cross-validation uses the same options.
  a.fit.sigma_noise_uT = std::max(a.fit.sigma_noise_uT, 0.0);
  a.read.full_scale_uT *= 0.995;
  if (a.sel.folds < 2) die("--folds must be at least 2");
  a.sel.fit = a.fit;
  a.sel.grid = a.grid;
  return a;
}

BenchSession load(const Args& a) {
  if (a.input.empty()) die(a.command + ": no bench CSV given");
  BenchSession s;
  std::string err;
  if (!read_bench_csv(a.input, a.read, s, err)) die(err);
  if (!a.quiet)
    std::fprintf(stderr, "magstride-calib: %zu points from %s (%zu saturated rows excluded)\n", s.points.size(),
                 a.input.c_str(), s.saturated_rows);
  return s;
}

FitResult fit_or_die(const BenchSession& s, const FitOptions& fo) {
  const FitResult r = fit_magnet(s.points, fo);
  if (!r.ok) die("fit failed: " + r.message, 1);
  return r;
}

json model_json(const MagnetModel& m) {
  json d = json::array();
  for (const Dipole& x : m.dipoles)
    d.push_back({{"moment_Am2", {x.moment_Am2.x(), x.moment_Am2.y(), x.moment_Am2.z()}},
                 {"centre_m", {x.centre_m.x(), x.centre_m.y(), x.centre_m.z()}}});
  return {{"dipoles", d},
          {"offset_uT", {m.offset_uT.x(), m.offset_uT.y(), m.offset_uT.z()}},
          {"soft_iron", {m.soft_iron[0], m.soft_iron[1], m.soft_iron[2], m.soft_iron[3], m.soft_iron[4]}}};
}

int cmd_fit(const Args& a) {
  const BenchSession s = load(a);
  const FitResult r = fit_or_die(s, a.fit);
  if (a.json_out) {
    json p = json::object();
    for (size_t i = 0; i < r.parameter_sigma.size(); ++i) p[r.parameter_names[i]] = r.parameter_sigma[i];
    std::printf("%s\n", json({{"points", s.points.size()}, {"saturated_rows", s.saturated_rows},
                              {"model", model_json(r.model)}, {"rms_uT", r.rms_uT}, {"chi2_per_dof", r.chi2_per_dof},
                              {"iterations", r.iterations}, {"covariance_ok", r.covariance_ok}, {"sigma", p}})
                             .dump(2).c_str());
    return 0;
  }
  std::printf("fit: %d dipole(s), %s, %d iterations, residual RMS %.4f uT per axis, chi2/dof %.2f\n",
              a.fit.dipoles, r.message.c_str(), r.iterations, r.rms_uT, r.chi2_per_dof);
  std::vector<double> v;
  for (const Dipole& d : r.model.dipoles) {
    for (int i = 0; i < 3; ++i) v.push_back(d.moment_Am2(i));
    for (int i = 0; i < 3; ++i) v.push_back(d.centre_m(i));
  }
  for (int i = 0; i < 3; ++i) v.push_back(r.model.offset_uT(i));
  if (a.fit.soft_iron)
    for (double e : r.model.soft_iron) v.push_back(e);
  for (size_t i = 0; i < v.size(); ++i) {
    if (r.covariance_ok)
      std::printf("  %-18s %14.6g  +/- %.3g\n", r.parameter_names[i].c_str(), v[i], r.parameter_sigma[i]);
    else
      std::printf("  %-18s %14.6g\n", r.parameter_names[i].c_str(), v[i]);
  }
  if (!r.covariance_ok) std::printf("  (covariance unavailable: rank-deficient)\n");
  return 0;
}

int cmd_select(Args a) {
  const BenchSession s = load(a);
  std::vector<Eigen::Vector3d> truth;
  std::string err;
  if (read_bench_truth(a.input, s, truth, err)) a.sel.truth = &truth;
  const SelectionResult r = cross_validate(s.points, a.sel, a.quiet ? nullptr : stderr);
  if (!a.plot.empty()) {
    const std::string title = std::to_string(a.sel.folds) + "-fold cross-validated error per distance band, " +
                              std::to_string(s.points.size()) + " bench points";
    if (!plot_bands(a.plot, title, r, err)) die("--plot: " + err);
  }
  if (a.json_out) {
    json models = json::array();
    for (const auto& m : r.models) {
      json bands = json::array();
      for (const auto& b : m.bands)
        bands.push_back({{"lo_m", b.lo_m}, {"hi_m", b.hi_m}, {"n", b.n}, {"outside_hull", b.outside_hull},
                         {"rms_uT", b.rms_uT}, {"rms_rel_pct", b.rms_rel_pct}, {"noise_floor_pct", b.noise_floor_pct},
                         {"truth_rms_rel_pct", b.truth_rms_rel_pct}});
      models.push_back({{"model", m.model}, {"bands", bands}, {"rms_rel_pct_10_40", m.rms_rel_pct_10_40},
                        {"truth_rms_rel_pct_10_40", m.truth_rms_rel_pct_10_40}});
    }
    std::printf("%s\n", json({{"points", s.points.size()}, {"folds", a.sel.folds}, {"models", models},
                              {"best", r.best}, {"blob_dipoles", r.best_dipoles}})
                             .dump(2).c_str());
    return 0;
  }
  std::printf("%d-fold cross-validated RMS error, %% of |B| per point (vs held-out readings%s)\n", a.sel.folds,
              truth.empty() ? "" : "; [vs noiseless truth]");
  std::printf("%-9s", "model");
  for (const auto& b : r.models.front().bands) std::printf("  %4.0f-%-4.0fcm     ", b.lo_m * 100, b.hi_m * 100);
  std::printf("  10-40cm\n");
  for (const auto& m : r.models) {
    std::printf("%-9s", m.model.c_str());
    for (const auto& b : m.bands) {
      if (truth.empty()) std::printf("  %8.3f%s       ", b.rms_rel_pct, b.outside_hull ? "*" : " ");
      else std::printf("  %6.3f [%6.3f]%s", b.rms_rel_pct, b.truth_rms_rel_pct, b.outside_hull ? "*" : " ");
    }
    std::printf("  %6.3f", m.rms_rel_pct_10_40);
    if (!truth.empty()) std::printf(" [%6.3f]", m.truth_rms_rel_pct_10_40);
    std::printf("\n");
  }
  std::printf("%-9s", "floor");
  for (const auto& b : r.models.front().bands) std::printf("  %8.3f        ", b.noise_floor_pct);
  std::printf("\n(* some held-out points outside the training hull: the dipole answered there)\n");
  std::printf("best: %s (blob built on dipole%d)\n", r.best.c_str(), r.best_dipoles);
  return 0;
}

int cmd_export(const Args& a) {
  if (a.output.empty()) die("export: no output blob (-o)");
  const BenchSession s = load(a);
  const FitResult r = fit_or_die(s, a.fit);
  GridSpec grid = a.grid;
  std::string grid_decision = a.grid_explicit ? "as asked" : "";
  if (!a.grid_explicit) {
    SelectionOptions so = a.sel;
    so.dipole_counts = {a.fit.dipoles};
    const SelectionResult cv = cross_validate(s.points, so, a.quiet ? nullptr : stderr);
    double with_grid = -1, without = -1;
    for (const auto& m : cv.models) {
      if (m.model == "blob") with_grid = m.rms_rel_pct_10_40;
      if (m.model == "dipole" + std::to_string(a.fit.dipoles)) without = m.rms_rel_pct_10_40;
    }
    grid.enabled = with_grid >= 0 && without >= 0 && with_grid < without;
    char buf[200];
    std::snprintf(buf, sizeof buf, "cross-validated 10-40 cm error %.3f%% with the grid, %.3f%% without", with_grid, without);
    grid_decision = buf;
    if (!a.quiet) std::fprintf(stderr, "magstride-calib: %s: %s the grid\n", buf, grid.enabled ? "keeping" : "dropping");
  }
  auto cal = std::make_unique<FieldCalibration>();
  ExportStats st;
  std::string err;
  if (!make_calibration(s.points, r.model, grid, a.id, *cal, st, err)) die("export: " + err, 1);
  size_t bytes = 0;
  if (!write_blob(a.output, *cal, bytes, err)) die(err, 1);
  if (a.json_out) {
    std::printf("%s\n", json({{"blob", a.output}, {"bytes", bytes}, {"dipoles", cal->dipole_count},
                              {"grid_nodes", st.nodes}, {"nodes_outside_hull", st.nodes_outside_hull},
                              {"fit_rms_uT", r.rms_uT}, {"grid", grid.enabled}, {"grid_decision", grid_decision}})
                             .dump(2).c_str());
  } else {
    std::printf("wrote %s: %zu bytes, %d dipole(s), %zu grid nodes (%zu outside the bench hull: zero residual), fit RMS %.4f uT\n",
                a.output.c_str(), bytes, cal->dipole_count, st.nodes, st.nodes_outside_hull, r.rms_uT);
  }
  return 0;
}

int cmd_dump(const Args& a) {
  if (a.input.empty()) die("dump: no blob given");
  auto cal = std::make_unique<FieldCalibration>();
  std::string err;
  if (!read_blob(a.input, *cal, err)) die(err, 1);
  std::printf("magstride calibration blob %s\n  format_version %u, calibration_id %u, size %zu bytes\n", a.input.c_str(),
              FieldCalibration::kFormatVersion, cal->calibration_id, encoded_size(*cal));
  for (int d = 0; d < cal->dipole_count; ++d) {
    const auto& x = cal->dipoles[d];
    std::printf("  dipole %d: moment [%.6g %.6g %.6g] A m^2, centre [%.6g %.6g %.6g] m\n", d, x.moment_Am2[0],
                x.moment_Am2[1], x.moment_Am2[2], x.centre_m[0], x.centre_m[1], x.centre_m[2]);
  }
  if (!cal->has_grid()) {
    std::printf("  no residual grid\n");
    return 0;
  }
  double mx = 0, ss = 0;
  for (int n = 0; n < cal->grid_nodes(); ++n) {
    const double v = std::sqrt(double(cal->grid_uT_m3[n][0]) * cal->grid_uT_m3[n][0] +
                               double(cal->grid_uT_m3[n][1]) * cal->grid_uT_m3[n][1] +
                               double(cal->grid_uT_m3[n][2]) * cal->grid_uT_m3[n][2]);
    mx = std::max(mx, v);
    ss += v * v;
  }
  std::printf("  residual grid %d x %d x %d (r, theta, phi) = %d nodes, r %.4g..%.4g m (log-spaced)\n", cal->n_r,
              cal->n_theta, cal->n_phi, cal->grid_nodes(), double(cal->r_min_m), double(cal->r_max_m));
  std::printf("  |r|^3 residual: RMS %.4g, max %.4g uT m^3\n", std::sqrt(ss / cal->grid_nodes()), mx);
  for (int ir = 0; ir < cal->n_r; ++ir) {
    const Eigen::Vector3d p = TabulatedField<double>::node_position(*cal, ir, 0, 0);
    const float* v = cal->grid_uT_m3[cal->node_index(ir, cal->n_theta / 2, 0)];
    std::printf("  r %.4f m: equator node residual [%.4g %.4g %.4g] uT\n", p.norm(), v[0] / std::pow(p.norm(), 3),
                v[1] / std::pow(p.norm(), 3), v[2] / std::pow(p.norm(), 3));
  }
  return 0;
}

int cmd_interp(const Args& a) {
  using clk = std::chrono::steady_clock;
  const BenchSession s = load(a);
  std::vector<Eigen::Vector3d> pos;
  double rmin = 1e9, rmax = 0;
  for (const BenchPoint& p : s.points) {
    pos.push_back(p.pos_m);
    rmin = std::min(rmin, p.pos_m.norm());
    rmax = std::max(rmax, p.pos_m.norm());
  }
  // The values: the raw readings (as scipy would get them) or the magnet
  // field; the timing is the same either way.
  std::vector<Eigen::Vector3d> val;
  for (const BenchPoint& p : s.points) val.push_back(p.field_uT);

  const auto t0 = clk::now();
  FieldTriangulation tri;
  std::string err;
  if (!tri.build(pos, val, !a.raw, err)) die(err, 1);
  const double build_s = std::chrono::duration<double>(clk::now() - t0).count();
  double export_s = 0.0, fit_s = 0.0;
  if (!a.output.empty()) {
    const auto t1 = clk::now();
    FitOptions fo = a.fit;
    fo.covariance = false;
    const FitResult r = fit_or_die(s, fo);
    fit_s = std::chrono::duration<double>(clk::now() - t1).count();
    auto cal = std::make_unique<FieldCalibration>();
    ExportStats st;
    if (!make_calibration(s.points, r.model, a.grid, a.id, *cal, st, err)) die(err, 1);
    size_t bytes = 0;
    if (!write_blob(a.output, *cal, bytes, err)) die(err, 1);
    export_s = std::chrono::duration<double>(clk::now() - t1).count();
  }

  std::mt19937_64 rng(a.sel.seed);
  std::normal_distribution<double> nd;
  std::uniform_real_distribution<double> ud(0.0, 1.0);
  const double q_lo = rmin * 1.2, q_hi = rmax * 0.9;  // inside the hull (the scan's shells are polyhedra)
  std::vector<Eigen::Vector3d> q(static_cast<size_t>(a.queries));
  for (auto& x : q) {
    Eigen::Vector3d d(nd(rng), nd(rng), nd(rng));
    x = std::cbrt(q_lo * q_lo * q_lo + ud(rng) * (q_hi * q_hi * q_hi - q_lo * q_lo * q_lo)) * d.normalized();
  }
  const auto nan_fallback = [](const Eigen::Vector3d&) { return Eigen::Vector3d::Constant(std::nan("")); };
  const auto t2 = clk::now();
  const auto res = tri.interpolate_batch(q, nan_fallback);
  const double batch_s = std::chrono::duration<double>(clk::now() - t2).count();
  const auto t3 = clk::now();
  size_t inside = 0;
  for (const auto& x : q) inside += tri.interpolate(x, nan_fallback).inside;
  const double seq_s = std::chrono::duration<double>(clk::now() - t3).count();

  if (!a.write_queries.empty() || !a.write_results.empty()) {
    rec::CsvWriter wq, wr;
    if (!a.write_queries.empty() && !wq.open(a.write_queries, {"x_m", "y_m", "z_m"}, {9, 9, 9}, err)) die(err, 1);
    if (!a.write_results.empty() && !wr.open(a.write_results, {"bx_uT", "by_uT", "bz_uT"}, {6, 6, 6}, err)) die(err, 1);
    for (size_t i = 0; i < q.size(); ++i) {
      if (!a.write_queries.empty()) wq.row(q[i].data());
      if (!a.write_results.empty()) wr.row(res[i].value.data());
    }
    if (!a.write_queries.empty() && !wq.close(err)) die(err, 1);
    if (!a.write_results.empty() && !wr.close(err)) die(err, 1);
  }
  const json j = {{"points", s.points.size()}, {"cells", tri.cells()}, {"queries", q.size()}, {"inside", inside},
                  {"triangulation_s", build_s}, {"fit_s", fit_s}, {"export_s", export_s},
                  {"build_s", build_s + export_s},
                  {"queries_per_s", double(q.size()) / batch_s},
                  {"sequential_queries_per_s", double(q.size()) / seq_s}};
  if (a.json_out) std::printf("%s\n", j.dump(2).c_str());
  else
    std::printf("%zu points, %zu tetrahedra: triangulation %.3f s, export %.3f s (fit %.3f s); %.0f queries/s batched, "
                "%.0f queries/s one by one from the previous cell\n",
                s.points.size(), tri.cells(), build_s, export_s, fit_s, j["queries_per_s"].get<double>(),
                j["sequential_queries_per_s"].get<double>());
  return 0;
}

}  // namespace

int magstride::calib::calib_main(int argc, char** argv) {
  Args a = parse(argc, argv);
  if (a.command == "fit") return cmd_fit(a);
  if (a.command == "select") return cmd_select(a);
  if (a.command == "export") return cmd_export(a);
  if (a.command == "dump") return cmd_dump(a);
  if (a.command == "interp") return cmd_interp(a);
  die("unknown command '" + a.command + "'; see --help");
}
