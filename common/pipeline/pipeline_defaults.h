// The navigation's default configuration, one definition for the firmware,
// the posix port and the offline evaluation: the settings table's defaults
// (common/pipeline/settings.h) at a rate and latitude. Built in double once at
// start-up: the constants then reach float by the same cast on every build,
// so the firmware and the evaluation run the same numbers.
#pragma once

#include "common/pipeline/nav_pipeline.h"

namespace magstride {

struct SilHeader;

// Every setting's default (SHOE detector with a centred ~12.5 ms window, ~30
// ms in fast gait, 40 ms minimum stance, 1 s alignment), WGS-84 gravity and
// the vertical Earth rate at latitude_rad.
PipelineConfig<double> default_pipeline_config(double rate_hz, double latitude_rad);

// A detector window of `seconds` at rate_hz, in samples, within 3..31.
int detector_window_samples(double seconds, double rate_hz);

// The clip repair's longest run of `seconds` at rate_hz, in samples,
// within 1..ClipRepair::kMaxRun.
int clip_run_samples(double seconds, double rate_hz);

// The same configuration in another scalar type: every setting of the table,
// member to member, and what is no setting (feet present, Earth rate, the
// magnet's axis).
template <typename T>
PipelineConfig<T> cast_config(const PipelineConfig<double>& c);

extern template PipelineConfig<float> cast_config<float>(const PipelineConfig<double>&);
extern template PipelineConfig<double> cast_config<double>(const PipelineConfig<double>&);

// The pipeline configuration a SIL stream asks for (common/protocol/sil_stream.h):
// the defaults at the stream's rate and latitude, its mode, feet, magnet
// geometry, fit delay, boot lever and clip repair.
PipelineConfig<float> sil_pipeline_config(const SilHeader& h);

}  // namespace magstride
