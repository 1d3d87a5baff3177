#pragma once
// The paper report (issue 10): Section 5 of the paper measured on the shared models by one
// command, `make paper`. Only calls to the public library and tables: every number comes from
// the run, except the paper's own published figures, which are labelled as the paper's.
//
// The program is split in three: measure.cpp runs the library and records every figure in one
// JSON document; markdown.cpp writes report.md from that document alone (so the tables cannot
// disagree with the JSON); environment.cpp says which machine and libraries did it.
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

namespace paper {

using Json = nlohmann::ordered_json;

// The sections of the report, each of which can be run alone (--only).
inline const std::vector<std::string> kSections = {"levels", "style", "triangulation", "outline",
                                                   "methods"};

struct Settings {
  std::string out = "paper-report";  // folder written
  std::string data;                  // shared data folder (models/ under it)
  std::vector<std::string> models;   // file names under models/; empty = the default list
  std::set<std::string> only;        // sections to run; empty = all
  int size = 1024;                   // pixels of the rendered image's longest side
  int outline_size = 320;            // the "small images" section
  double outline_fraction = 0.4;     // of the full mesh's facets
  int repeats = 3;                   // timed runs of the main model's levels (median)
  int picture_size = 512;            // previews and heat maps
  bool smoke = false;                // a tiny synthetic input instead of the shared models
  std::string command;               // how the program was invoked, for the report
};

bool wants(const Settings& s, const std::string& section);

// Runs every section asked for, writes pictures under settings.out and returns the document.
// Models that are absent or fail are recorded as skipped, with the reason.
Json measure(const Settings& settings);

// The methods section (methods.cpp): Table 1, Table 2 and Fig. 11 of the paper, every method on
// the shared models. Absent models go to `skipped`, failed ones to `failures`.
Json measure_methods(const Settings& settings, Json& skipped, Json& failures);

// The machine, its load, the libraries compiled in and the repository's commit.
Json environment();
// The load average now (1, 5, 15 minutes).
Json load_average();

// report.md from the document measure() returned (with "environment" and "run" filled in).
std::string markdown(const Json& report);

}  // namespace paper
