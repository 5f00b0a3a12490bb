#pragma once

#include <string>
#include <vector>

namespace orthofuse {

// `orthofuse eval`: scores a session folder (mosaic, keyframes.csv, sync.json) against a
// simulated flight's ground truth (truth/ortho.tif, truth/poses.csv, truth/scenario.yaml).
// Writes eval.json (every number with its unit in the key name), the PNG plots
// eval_shift_field.png, eval_error_vs_time.png and eval_error_cdf.png, and prints a
// one-screen summary to stdout. docs/evaluation.md defines every metric.
struct EvalArgs {
  std::string truth_dir;   // the flight folder, or its truth/ folder
  std::string result_dir;  // the session folder to score
  std::string mosaic;      // optional: the mosaic raster ("" = result_dir/mosaic.tif, else .vrt)
  std::string out_dir;     // where eval.json and the plots go ("" = result_dir)
};

// Runs the evaluation; returns the process exit code (0 on success). What the result lacks
// (no mosaic, no keyframes.csv, no sync.json) is skipped with a note; nothing at all to score
// is an error. Throws InputError naming the file (and line or key) for unusable input: a
// truth folder without ortho.tif, keyframes.csv with a missing column, a raster without
// georeference, a scenario.yaml without the world origin. Single-threaded caller; uses
// OpenCV's and GDAL's worker threads inside.
int RunEval(const EvalArgs& args);

// `orthofuse eval-suite DIR_OR_EVAL_JSON... [--out DIR]`: the summary of many runs. Reads
// every eval.json (given, or found under the given folders), writes suite.md (a Markdown
// table: one row per run, the columns of kSuiteMetrics), suite.csv, and one cumulative plot
// per metric, suite_better_than_<key>.png ("how many runs were better than x"), one line per
// group of runs (flat / hilly ground x forward / reversed playback, from each run's
// truth/scenario.yaml) plus "all". Prints the table. Throws InputError when no eval.json is
// found or one cannot be parsed.
struct EvalSuiteArgs {
  std::vector<std::string> inputs;  // folders (searched recursively) or eval.json files
  std::string out_dir;              // "" = the first input folder
};
int RunEvalSuite(const EvalSuiteArgs& args);

// One suite metric: its eval.json location, table heading and direction.
struct SuiteMetric {
  const char* section;   // "mosaic", "trajectory", "sync"
  const char* key;       // e.g. "abs_shift_m"
  const char* heading;   // table column, e.g. "shift m"
  bool lower_is_better;  // errors; false for PSNR, SSIM, coverage
  bool plot_abs;         // the cumulative plot uses |value| (t_vg error)
  double plot_offset;    // ... of |value − offset| (the seam ratio's ideal is 1)
};
extern const std::vector<SuiteMetric> kSuiteMetrics;

// One run of a suite: its name (the folder of its eval.json, without a trailing "result"),
// group ("flat forward", "hilly reversed", ...; "" when its truth is unknown) and the value of
// each kSuiteMetrics entry (NaN when absent or null).
struct SuiteRun {
  std::string name;
  std::string group;
  std::vector<double> values;
};
// Reads one eval.json; `name` as above. Throws InputError naming the file when unparsable.
SuiteRun ReadSuiteRun(const std::string& eval_json_path, const std::string& name);

}  // namespace orthofuse
