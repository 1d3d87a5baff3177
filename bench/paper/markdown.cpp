// report.md from the report's JSON document alone: every number printed here is read from it,
// so the tables and report.json cannot disagree.
#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <string>

#include "paper.h"

namespace paper {
namespace {

std::string format(const char* f, ...) {
  char buffer[1024];
  va_list args;
  va_start(args, f);
  std::vsnprintf(buffer, sizeof buffer, f, args);
  va_end(args);
  return buffer;
}

double num(const Json& j, const char* key) {
  return j.is_object() && j.contains(key) && j[key].is_number() ? j[key].get<double>() : NAN;
}

// j[key], or null when j has no such member (a const json's operator[] must not miss).
const Json& field(const Json& j, const char* key) {
  static const Json none;
  return j.is_object() && j.contains(key) ? j[key] : none;
}

// Fixed decimals, "-" for a missing value.
std::string fixed(double v, int decimals) {
  return std::isfinite(v) ? format("%.*f", decimals, v) : "-";
}
// A fraction as a percentage.
std::string percent(double fraction, int decimals) {
  return std::isfinite(fraction) ? format("%.*f%%", decimals, 100 * fraction) : "-";
}
std::string megabytes(const Json& sizes, const char* key) {
  return sizes.contains(key) ? format("%.2f", sizes[key].get<double>() / 1e6) : "-";
}
std::string integer(const Json& j, const char* key) {
  return j.contains(key) && j[key].is_number() ? format("%lld", j[key].get<long long>()) : "-";
}
std::string stage(const Json& level, const char* name) {
  const Json& s = level["stage_seconds"];
  return s.contains(name) ? fixed(s[name].get<double>(), 3) : "-";
}
std::string image(const std::string& file, int width) {
  return format("<img src=\"%s\" width=\"%d\">", file.c_str(), width);
}

std::string header(const std::vector<std::string>& columns) {
  std::string out = "|", rule = "|";
  // A leading '!' marks a left-aligned (text) column.
  for (const std::string& c : columns) {
    const bool text = !c.empty() && c[0] == '!';
    out += " " + (text ? c.substr(1) : c) + " |";
    rule += text ? "---|" : "---:|";
  }
  return out + "\n" + rule + "\n";
}
std::string row(const std::vector<std::string>& cells) {
  std::string out = "|";
  for (const std::string& c : cells) out += " " + c + " |";
  return out + "\n";
}

// The level of one model and energy by label ("full", "k=5/9"), or null.
const Json* level_of(const Json& model, const std::string& energy, const std::string& label) {
  if (!model.contains("energies") || !model["energies"].contains(energy)) return nullptr;
  for (const Json& l : model["energies"][energy]["levels"])
    if (l["label"] == label) return &l;
  return nullptr;
}

void environment_section(const Json& r, std::string& md) {
  const Json& env = r["environment"];
  const Json& run = r["run"];
  const Json& m = env["machine"];
  const std::string invoked = run["invoked_as"].get<std::string>();
  md += "Made on " + run["started"].get<std::string>() + " by `" +
        (invoked.empty() ? run["command"].get<std::string>() : invoked) + "`";
  if (!invoked.empty()) md += " (which ran `" + run["command"].get<std::string>() + "`)";
  md += format(", in %.0f s.\n\n", num(run, "seconds"));
  md += "- **Repository**: commit `" + env["git"]["commit"].get<std::string>() + "`";
  if (env["git"]["uncommitted_changes"].get<bool>()) md += " with uncommitted changes";
  md += "\n";
  const double cores = m["cores"].get<double>();
  md += format("- **Machine**: %s, %d cores, %.1f GiB, %s; this process ran at nice %d.\n",
               m["cpu"].get<std::string>().c_str(), static_cast<int>(cores),
               m["memory_gib"].get<double>(), m["os"].get<std::string>().c_str(),
               m["nice"].get<int>());
  if (run["load_average_start"].is_array()) {
    const Json& a = run["load_average_start"];
    md += format("- **Load average** at the start %.2f, %.2f, %.2f (1, 5, 15 min)",
                 a[0].get<double>(), a[1].get<double>(), a[2].get<double>());
    if (run.contains("load_average_end") && run["load_average_end"].is_array())
      md += format(", at the end %.2f", run["load_average_end"][0].get<double>());
    md += a[0].get<double>() > 0.5 * cores
              ? format(
                    ": the machine was loaded by other work (%.1f runnable jobs on %d cores), "
                    "so the times are longer than an idle machine's.\n",
                    a[0].get<double>(), static_cast<int>(cores))
              : ".\n";
  }
  md += "- **Libraries** (the headers this build compiled against):";
  bool first = true;
  for (const auto& [name, version] : env["libraries"].items()) {
    md += (first ? " " : ", ") + name + " " + version.get<std::string>();
    first = false;
  }
  md += ".\n";
  const Json& st = run["settings"];
  md += format(
      "- **Settings**: %s; models rendered at %d px on the longest side (%s); beta 0.1, "
      "delta 15 (the defaults), a plaque over the whole image.\n",
      st["smoke"].get<bool>() ? "**smoke run on a synthetic image**" : "shared models",
      st["size"].get<int>(), st["view"].get<std::string>().c_str());
  md += "\n";
}

void inputs_section(const Json& r, std::string& md) {
  md += "## Inputs\n\n";
  if (r.contains("levels") && !r["levels"].empty()) {
    md += header({"!model", "!file", "model triangles", "image (px)", "object pixels", "render s"});
    for (const Json& m : r["levels"]) {
      const Json& in = m["input"];
      md += row({in["name"].get<std::string>(), "`" + in["file"].get<std::string>() + "`",
                 integer(in, "model_triangles"),
                 format("%d x %d", in["width"].get<int>(), in["height"].get<int>()),
                 integer(in, "object_pixels"), fixed(num(in, "render_seconds"), 3)});
    }
    md += "\n";
  }
  for (const Json& s : r["skipped"])
    md += "- Skipped **" + s["model"].get<std::string>() + "**: " + s["reason"].get<std::string>() +
          "\n";
  for (const Json& f : r["failures"])
    md += "- **Failed**: " + f["model"].get<std::string>() + " in section " +
          f["section"].get<std::string>() + ": " + f["error"].get<std::string>() + "\n";
  md += "\n";
}

const std::vector<std::string> kLabels = {"full", "k=1/2", "k=5/9", "k=5/7"};

void levels_section(const Json& r, std::string& md) {
  const Json& paper = r["paper"]["fig6"];
  const Json& main = r["levels"].front();
  const std::string name = main["input"]["name"].get<std::string>();
  md += "## Fig. 6 and Fig. 1: levels of detail\n\n";
  md += "The paper's own figures (" + paper["caption"].get<std::string>() +
        "; model: " + paper["model"].get<std::string>() +
        "). The paper counts the facets of the relief without resampling, which is the object "
        "only: compare them with the **object facets** column (facets with a vertex free to "
        "move; the plaque's background adds the rest of **facets**).\n\n";
  md +=
      "\"time\" is make_relief's wall time in this process (features, meshing, assembly, "
      "factorisation, solve, checks; not reading or rendering the model, not writing files, "
      "not the full-resolution reference used to measure the error). Sizes are the binary STL "
      "and binary PLY that write_mesh makes, counted in memory (MB = 10^6 bytes). Stage "
      "columns are seconds; resample includes seeding, CVT and Delaunay.\n\n";
  for (const std::string energy : {"gradient", "paper"}) {
    if (!main["energies"].contains(energy)) continue;
    const Json& e = main["energies"][energy];
    const int runs = e.contains("timing_runs") ? e["timing_runs"].get<int>() : 1;
    md += "**" + name + ", " + energy + " energy**" +
          (energy == "paper" ? " (Eq. 5, the paper's)" : " (the default)") +
          (runs > 1 ? format(", times (and each stage's) are medians of %d runs", runs)
                    : ", one run") +
          ":\n\n";
    md += header({"!level", "facets", "object facets", "object ratio", "features", "distance",
                  "resample", "assemble", "factor", "solve", "check", "time s", "STL MB", "PLY MB",
                  "paper's facets", "paper's s"});
    for (const std::string& label : kLabels) {
      const Json* l = level_of(main, energy, label);
      if (!l) continue;
      std::string paper_facets = "-", paper_seconds = "-";
      for (const Json& p : paper["rows"])
        if (p["label"] == label) {
          paper_facets = format("%lldk", p["facets"].get<long long>() / 1000);
          paper_seconds = fixed(p["seconds"].get<double>(), 1);
        }
      md += row({label, integer(*l, "facets"), integer(*l, "object_facets"),
                 fixed(num(*l, "object_facet_ratio"), 3), stage(*l, "features"),
                 stage(*l, "distance"), stage(*l, "resample"), stage(*l, "assemble"),
                 stage(*l, "factor"), stage(*l, "solve"), stage(*l, "check"),
                 fixed(num(*l, "seconds"), 3), megabytes((*l)["sizes"], "stl_bytes"),
                 megabytes((*l)["sizes"], "ply_bytes"), paper_facets, paper_seconds});
    }
    md += "\n";
  }
  md += "Table 1 of the paper gives its times for whole runs (\"Ours\"):";
  for (const auto& [model, seconds] : r["paper"]["table1_ours_seconds"].items())
    md += format(" %s %.2f s,", model.c_str(), seconds.get<double>());
  md.back() = '.';
  md +=
      " The machine, solver (TAUCS Cholesky) and image sizes differ, so only the ratios between "
      "levels compare.\n\n";

  md += "**Every model** (one run each";
  md += r["levels"].size() > 1 ? ", except the times above" : "";
  md += "; the meshes, hence facets and sizes, do not depend on the energy):\n\n";
  md += header({"!model", "!level", "facets", "object facets", "object ratio", "time s (gradient)",
                "time s (paper)", "STL MB", "PLY MB"});
  for (const Json& m : r["levels"])
    for (const std::string& label : kLabels) {
      const Json* g = level_of(m, "gradient", label);
      const Json* p = level_of(m, "paper", label);
      if (!g) continue;
      md += row({m["input"]["name"].get<std::string>(), label, integer(*g, "facets"),
                 integer(*g, "object_facets"), fixed(num(*g, "object_facet_ratio"), 3),
                 fixed(num(*g, "seconds"), 3), p ? fixed(num(*p, "seconds"), 3) : "-",
                 megabytes((*g)["sizes"], "stl_bytes"), megabytes((*g)["sizes"], "ply_bytes")});
    }
  md += "\n";
}

void distance_section(const Json& r, std::string& md) {
  md += "## Fig. 7: D_H of each level against the full-resolution relief\n\n";
  md +=
      "D_H is Eq. 8 (surface_distance): for every vertex of the level, the distance to the "
      "nearest point of the full-resolution relief's surface (same energy, beta, delta), in "
      "% of that relief's bounding-box diagonal, as the paper normalises. \"reverse\" is the "
      "other direction, from the full relief's vertices to the level's surface (same "
      "normalisation): it sees what the level misses between its own vertices, and is the only "
      "one of the two that sees the error-driven mesh's error, whose vertices lie on the full "
      "relief (its Eq. 8 is zero). To keep the run within minutes, the models with heat maps "
      "get every measurement; the others get the error-driven mesh for the gradient energy "
      "only, the reverse distance only for it and only at k = 5/9 (\"-\": not measured; the "
      "reverse queries are most of the report's time). "
      "Beside them the height error on the pixel grid (HeightError: object pixels, % of the "
      "full relief's height range), height_error against the full run's heights, which is what "
      "compare_with_full reports (report.json has both for one level: "
      "error_vs_full_by_compare_with_full); it does not shrink with the plaque's size as the "
      "diagonal does. \"error mode\" is `--mesh error` (MeshMode::Error) with "
      "options.triangles set to the adaptive level's facet count; its time includes its own "
      "full-resolution solve.\n\n";
  md += header({"!model", "!energy", "!level", "facets", "D_H max", "D_H RMS", "reverse max",
                "reverse RMS", "height RMS", "height max", "error mode facets", "D_H max",
                "reverse max", "reverse RMS", "height RMS", "height max", "error mode s"});
  for (const Json& m : r["levels"])
    for (const std::string energy : {"gradient", "paper"})
      for (const std::string& label : kLabels) {
        const Json* l = level_of(m, energy, label);
        if (!l || !l->contains("dh")) continue;
        const Json& d = (*l)["dh"];
        const Json& rd = field(*l, "dh_reverse");
        const Json& h = (*l)["error_vs_full"];
        const Json& em = field(*l, "error_mode");
        md +=
            row({m["input"]["name"].get<std::string>(), energy, label, integer(*l, "facets"),
                 percent(num(d, "max_relative"), 3), percent(num(d, "rms_relative"), 4),
                 percent(num(rd, "max_relative"), 3), percent(num(rd, "rms_relative"), 4),
                 percent(num(h, "rms"), 3), percent(num(h, "max"), 2), integer(em, "facets"),
                 percent(num(field(em, "dh"), "max_relative"), 4),
                 percent(num(field(em, "dh_reverse"), "max_relative"), 4),
                 percent(num(field(em, "dh_reverse"), "rms_relative"), 5),
                 percent(num(field(em, "error_vs_full"), "rms"), 4),
                 percent(num(field(em, "error_vs_full"), "max"), 3), fixed(num(em, "seconds"), 3)});
      }
  md += "\n";

  // Means over the models, per energy and level: what the defaults are chosen from.
  md += "Means over the models measured (in brackets: over how many, where fewer):\n\n";
  md += header({"!energy", "!level", "models", "adaptive D_H max", "adaptive reverse max",
                "adaptive height RMS", "error mode reverse max", "error mode height RMS"});
  for (const std::string energy : {"gradient", "paper"})
    for (const std::string label : {"k=1/2", "k=5/9", "k=5/7"}) {
      // Means of each column over the models that have it (reverse distances are measured
      // for some only).
      double n = 0;
      std::vector<double> sum(5, 0.0), count(5, 0.0);
      for (const Json& m : r["levels"]) {
        const Json* l = level_of(m, energy, label);
        if (!l || !l->contains("dh")) continue;
        n += 1;
        const Json& em = field(*l, "error_mode");
        const double values[5] = {
            num((*l)["dh"], "max_relative"), num(field(*l, "dh_reverse"), "max_relative"),
            num((*l)["error_vs_full"], "rms"), num(field(em, "dh_reverse"), "max_relative"),
            num(field(em, "error_vs_full"), "rms")};
        for (int i = 0; i < 5; ++i)
          if (std::isfinite(values[i])) {
            sum[i] += values[i];
            count[i] += 1;
          }
      }
      if (n == 0) continue;
      // A mean over fewer models than the row's says over how many.
      auto mean = [&](int i, int decimals) {
        if (count[i] == 0) return std::string("-");
        const std::string m = percent(sum[i] / count[i], decimals);
        return count[i] < n ? m + format(" (%.0f)", count[i]) : m;
      };
      md += row({energy, label, format("%.0f", n), mean(0, 3), mean(1, 3), mean(2, 3), mean(3, 4),
                 mean(4, 4)});
    }
  md += "\n";

  for (const Json& main : r["levels"])
    for (const std::string energy : {"gradient", "paper"}) {
      if (!main["energies"].contains(energy) || !main["energies"][energy].contains("heatmaps"))
        continue;
      const Json& h = main["energies"][energy]["heatmaps"];
      md += format(
          "**%s, %s energy** (the full relief's diagonal is %.1f px). First row: the full "
          "relief, then Eq. 8 on each adaptive level's vertices (the paper's Fig. 7), colour scale "
          "0 to %.3f px; second: the full relief's vertices coloured by their distance to the "
          "adaptive level; third: the same for the error-driven mesh at the same facet count; "
          "these two rows share the scale 0 to %.3f px.\n\n",
          main["input"]["name"].get<std::string>().c_str(), energy.c_str(),
          num((*level_of(main, energy, "k=5/9"))["dh"], "diagonal"), num(h, "scale_max_forward"),
          num(h, "scale_max_reverse"));
      std::vector<std::string> forward = {image(h["full_preview"].get<std::string>(), 200)},
                               reverse = {"adaptive, reverse"}, error = {"error mode, reverse"};
      for (const Json& p : h["pictures"]) {
        const std::string kind = p["kind"].get<std::string>();
        (kind == "forward"   ? forward
         : kind == "reverse" ? reverse
                             : error)
            .push_back(image(p["file"], 200));
      }
      md += header({"!", "!k = 1/2", "!k = 5/9", "!k = 5/7"});
      md += row(forward) + row(reverse) + row(error) + "\n";
    }
}

void size_section(const Json& r, std::string& md) {
  const Json& main = r["levels"].front();
  const Json* full = level_of(main, "gradient", "full");
  const Json* k59 = level_of(main, "gradient", "k=5/9");
  if (!full || !k59) return;
  const Json& claim = r["paper"]["size_claim"];
  md += "## The size claim\n\n";
  md += "The paper: \"" + claim["text"].get<std::string>() + "\" (a ratio of " +
        fixed(claim["others_mb"].get<double>() / claim["ours_mb"].get<double>(), 1) +
        "). Measured on the " + main["input"]["name"].get<std::string>() +
        " (gradient energy), full resolution against k = 5/9, as a plaque and as a cut-out "
        "(object and rim only, closer to the paper's object-only 686k facets):\n\n";
  md +=
      header({"!relief", "facets", "STL MB", "PLY MB", "full / k=5/9 (STL)", "full / k=5/9 (PLY)"});
  auto size_of = [](const Json& l, const char* key) { return l["sizes"][key].get<double>(); };
  md += row({"plaque, full", integer(*full, "facets"), megabytes((*full)["sizes"], "stl_bytes"),
             megabytes((*full)["sizes"], "ply_bytes"), "", ""});
  md += row({"plaque, k=5/9", integer(*k59, "facets"), megabytes((*k59)["sizes"], "stl_bytes"),
             megabytes((*k59)["sizes"], "ply_bytes"),
             fixed(size_of(*full, "stl_bytes") / size_of(*k59, "stl_bytes"), 2),
             fixed(size_of(*full, "ply_bytes") / size_of(*k59, "ply_bytes"), 2)});
  if (main.contains("cutout") && main["cutout"].size() == 2) {
    const Json& cf = main["cutout"][0];
    const Json& ck = main["cutout"][1];
    md += row({"cut-out, full", integer(cf, "facets"), megabytes(cf["sizes"], "stl_bytes"),
               megabytes(cf["sizes"], "ply_bytes"), "", ""});
    md += row({"cut-out, k=5/9", integer(ck, "facets"), megabytes(ck["sizes"], "stl_bytes"),
               megabytes(ck["sizes"], "ply_bytes"),
               fixed(size_of(cf, "stl_bytes") / size_of(ck, "stl_bytes"), 2),
               fixed(size_of(cf, "ply_bytes") / size_of(ck, "ply_bytes"), 2)});
  }
  md += "\n";
}

void triangulation_section(const Json& r, std::string& md) {
  const Json& f = r["fig3"];
  md += "## Fig. 3: planar triangulations\n\n";
  md += format(
      "The %s rendered at %d px (%d x %d, so that the triangles can be seen; the "
      "levels above use the same meshing at %d px), at the paper's Fig. 3 values k = "
      "5/8, 5/9, 1/2 and at Fig. 6's 5/7. Dark edges join object vertices.\n\n",
      f["model"].get<std::string>().c_str(), f["size"].get<int>(), f["input"]["width"].get<int>(),
      f["input"]["height"].get<int>(), r["run"]["settings"]["size"].get<int>());
  std::vector<std::string> labels, pictures, counts;
  for (const Json& row_json : f["rows"]) {
    labels.push_back("!k = " + row_json["k"].get<std::string>());
    pictures.push_back(image(row_json["picture"], 240));
    counts.push_back(format(
        "%lld facets, %lld object facets (ratio %.3f)", row_json["facets"].get<long long>(),
        row_json["object_facets"].get<long long>(), row_json["object_facet_ratio"].get<double>()));
  }
  md += header(labels) + row(pictures) + row(counts) + "\n";
  if (r.contains("levels") && !r["levels"].empty()) {
    const Json& main = r["levels"].front();
    std::string links;
    for (const std::string label : {"k=1/2", "k=5/9", "k=5/7"}) {
      const Json* l = level_of(main, "gradient", label);
      if (l && l->contains("triangulation_picture"))
        links += " [" + label + "](" + (*l)["triangulation_picture"].get<std::string>() + ")";
    }
    if (!links.empty())
      md += "The triangulations of the " + main["input"]["name"].get<std::string>() +
            " at full size:" + links + ".\n\n";
  }
}

void style_table(const Json& fig, const std::string& varied, std::string& md) {
  md += header({"!" + varied, "facets", "relief height px", "appearance mean", "median", "p95",
                "max", "time s", "!front", "!oblique"});
  for (const Json& l : fig["rows"]) {
    const Json& a = l["appearance_degrees"];
    md += row({fixed(num(l, varied.c_str()), 2), integer(l, "facets"),
               fixed(num(l, "relief_height_px"), 2), fixed(num(a, "mean"), 2) + " deg",
               fixed(num(a, "median"), 2), fixed(num(a, "p95"), 2), fixed(num(a, "max"), 1),
               fixed(num(l, "seconds"), 3), image(l["preview_front"], 200),
               image(l["preview_oblique"], 200)});
  }
  md += "\n";
}

void style_section(const Json& r, std::string& md) {
  md += "## Fig. 8 and Fig. 9: delta and beta\n\n";
  md += "The " + r["fig8"]["model"].get<std::string>() +
        " at k = 5/9 (adaptive, gradient energy, plaque; the paper's Fig. 8 is its Oldman, Fig. 9 "
        "its Buddha). Relief height: highest minus lowest point, pixels. Appearance error "
        "(appearance_error, measure_appearance): per object pixel the angle between the input "
        "normal and the relief's normal, degrees. Previews as `basrelief relief --preview "
        "[--oblique]` draws them.\n\n";
  md += "**Fig. 8**: beta = 0.1, delta = 1, 6, 11, 16.\n\n";
  style_table(r["fig8"], "delta", md);
  md += "**Fig. 9**: delta = 15, beta = 0.01, 0.1, 0.5, 1.0.\n\n";
  style_table(r["fig9"], "beta", md);
}

void outline_section(const Json& r, std::string& md) {
  const Json& o = r["outline"];
  md += "## Small images with much outline\n\n";
  md += format(
      "Each model rendered at %d px (longest side), gradient energy, beta 0.1, delta 15, "
      "plaque. Adaptive: k = 5/9 with options.triangles = %.0f%% of the full mesh's facets "
      "(plaque included), with the default facet target (pixels) and with the paper's "
      "(FacetTarget::Vertices, \"vertex target\"); error mode (`--mesh error`) with "
      "options.triangles = the adaptive mesh's facet count. Height errors are "
      "compare_with_full's (HeightError): object pixels, %% of the full relief's height range; "
      "\"outline\" is the RMS over object pixels within 5 px of the background, \"interior\" "
      "over the rest. Reverse D_H max: from the full relief's vertices to the mesh, %% of the "
      "full relief's diagonal. Rerun this section alone with `make paper ONLY=outline` (or "
      "`basrelief_paper --only outline`).\n\n",
      o["size"].get<int>(), 100 * o["fraction"].get<double>());
  md +=
      header({"!model", "image", "full facets", "adaptive facets", "RMS", "max", "p99",
              "RMS outline", "RMS interior", "reverse D_H max", "vertex target: RMS", "max",
              "RMS outline", "error mode facets", "RMS", "max", "RMS outline", "reverse D_H max"});
  double lo_rms = INFINITY, hi_rms = 0, lo_max = INFINITY, hi_max = 0, lo_e = INFINITY, hi_e = 0;
  for (const Json& x : o["rows"]) {
    const Json& a = x["adaptive"];
    const Json& v = x["adaptive_vertex_target"];
    const Json& e = x["error_mode"];
    const Json& ha = a["error_vs_full"];
    const Json& hv = v["error_vs_full"];
    const Json& he = e["error_vs_full"];
    lo_rms = std::min(lo_rms, num(ha, "rms"));
    hi_rms = std::max(hi_rms, num(ha, "rms"));
    lo_max = std::min(lo_max, num(ha, "max"));
    hi_max = std::max(hi_max, num(ha, "max"));
    lo_e = std::min(lo_e, num(he, "rms"));
    hi_e = std::max(hi_e, num(he, "rms"));
    md += row({x["input"]["name"].get<std::string>(),
               format("%d x %d", x["input"]["width"].get<int>(), x["input"]["height"].get<int>()),
               integer(x["full"], "facets"), integer(a, "facets"), percent(num(ha, "rms"), 2),
               percent(num(ha, "max"), 1), percent(num(ha, "p99"), 2),
               percent(num(ha, "rms_near_outline"), 2), percent(num(ha, "rms_interior"), 2),
               percent(num(a["dh_reverse"], "max_relative"), 3), percent(num(hv, "rms"), 2),
               percent(num(hv, "max"), 1), percent(num(hv, "rms_near_outline"), 2),
               integer(e, "facets"), percent(num(he, "rms"), 3), percent(num(he, "max"), 3),
               percent(num(he, "rms_near_outline"), 3),
               percent(num(e["dh_reverse"], "max_relative"), 4)});
  }
  md += "\n";
  if (!o["rows"].empty())
    md += "Over these models the adaptive relief lands " + percent(lo_rms, 2) + " to " +
          percent(hi_rms, 2) + " RMS from the full one (max " + percent(lo_max, 1) + " to " +
          percent(hi_max, 1) + "); the error-driven mesh at the same facet count " +
          percent(lo_e, 3) + " to " + percent(hi_e, 3) + " RMS.\n\n";
  for (const Json& x : o["rows"])
    if (x["adaptive"].contains("heatmap")) {
      md += "Where each mesh leaves the full relief, " + x["input"]["name"].get<std::string>() +
            " (the full relief's vertices coloured by their distance to the mesh, one scale): "
            "adaptive " +
            image(x["adaptive"]["heatmap"].get<std::string>(), 300) + " error mode " +
            image(x["error_mode"]["heatmap"].get<std::string>(), 300) + "\n\n";
    }
}

// The paper's published table row for a model by the paper's name, or null.
const Json* paper_row(const Json& table, const std::string& name) {
  if (name.empty()) return nullptr;
  for (const Json& row : table["rows"])
    if (row["model"] == name) return &row;
  return nullptr;
}

// The paper's value in `table` for a method's paper column, "-" where it has none.
std::string paper_value(const Json& table, const Json* row, const std::string& column,
                        int decimals) {
  if (!row) return "-";
  const Json& columns = table["columns"];
  for (std::size_t i = 0; i < columns.size(); ++i)
    if (columns[i] == column) return fixed((*row)["values"][i].get<double>(), decimals);
  return "-";
}

// Whether one of the measured methods stands for the paper's column (else the paper's numbers for
// it get a column of their own at the end).
bool has_column(const Json& columns, const std::string& paper_column) {
  return std::any_of(columns.begin(), columns.end(),
                     [&](const Json& c) { return c["paper_column"] == paper_column; });
}

void methods_section(const Json& r, std::string& md) {
  const Json& m = r["methods"];
  const Json& t1 = r["paper"]["table1"];
  const Json& t2 = r["paper"]["table2"];
  md += "## Table 1, Table 2 and Fig. 11: the other methods\n\n";
  // In pieces: format() holds 1024 characters.
  md += format(
      "Each model rendered at %d px (longest side, from the front: report.json says each view) "
      "to a normal image and a depth image; every method makes its relief at the same highest "
      "point, %s, heights in pixels: ",
      m["size"].get<int>(), m["height"].get<std::string>().c_str());
  md +=
      "`paper` from the normals with its adaptive mesh at k = 5/9 (gradient energy, beta 0.1, "
      "delta 15, plaque), `weyrich2007` and `sun2009` from the depth, `ji2014` from the "
      "normals, `schuller2014` from the model itself (deformed within a slab of that height, "
      "then rendered to depth from the same view), each of these with its defaults and the "
      "error-driven mesh within 0.2% of the height (the command's default). ";
  md += format(
      "Time: make_relief's wall time, median of %d runs (no model reading, rendering or file "
      "writing). ",
      m["repeats"].get<int>());
  md +=
      "D_H: Eq. 8 from each relief's vertices to the paper's relief and from the paper's "
      "relief's vertices to it, the larger of the two divided by the diagonal of the paper's "
      "relief's bounding box (plaque included). Appearance: mean angle between the rendered "
      "normals and each relief's normals over the object's pixels, at the common height. ";
  md +=
      "Numbers in the columns marked \"paper's\" are the paper's own (Tables 1 and 2), on its "
      "machine, its models and its renders, beside ours where it names the same model. Rerun "
      "this section alone with `make paper ONLY=methods`.\n\n";
  std::vector<std::string> cols = {"!model", "image"};
  for (const Json& c : m["columns"]) {
    cols.push_back(c["method"].get<std::string>() + " s");
    if (!c["paper_column"].get<std::string>().empty())
      cols.push_back("paper's " + c["paper_column"].get<std::string>());
  }
  const std::string schuller = "Schüller et al. [26]";
  const bool schuller_measured = has_column(m["columns"], schuller);
  if (!schuller_measured) cols.push_back("paper's " + schuller);
  md += "**Table 1's analogue: seconds.**\n\n" + header(cols);
  for (const Json& x : m["models"]) {
    const Json* published = paper_row(t1, x["paper_name"].get<std::string>());
    std::vector<std::string> cells = {
        x["name"].get<std::string>() +
            (published ? " (" + x["paper_name"].get<std::string>() + ")" : ""),
        format("%d x %d", x["width"].get<int>(), x["height"].get<int>())};
    for (const Json& c : m["columns"]) {
      std::string ours = "-";
      for (const Json& row : x["methods"])
        if (row["method"] == c["method"]) ours = fixed(num(row, "seconds"), 3);
      cells.push_back(ours);
      if (!c["paper_column"].get<std::string>().empty())
        cells.push_back(paper_value(t1, published, c["paper_column"], 2));
    }
    if (!schuller_measured) cells.push_back(paper_value(t1, published, schuller, 2));
    md += row(cells);
  }
  md += "\nThe paper's Table 1 also has Oldman (" +
        paper_value(t1, paper_row(t1, "Oldman"), "Ours", 2) +
        " s for its method), a model the shared data does not hold.\n\n";

  cols = {"!model"};
  for (const Json& c : m["columns"]) {
    if (c["method"] == "paper") continue;
    cols.push_back(c["method"].get<std::string>() + " D_H");
    if (!c["paper_column"].get<std::string>().empty())
      cols.push_back("paper's " + c["paper_column"].get<std::string>());
  }
  if (!schuller_measured) cols.push_back("paper's " + schuller);
  md +=
      "**Table 2's analogue: D_H against the paper's method** (fraction of the diagonal, as "
      "the paper prints it).\n\n" +
      header(cols);
  for (const Json& x : m["models"]) {
    const Json* published = paper_row(t2, x["paper_name"].get<std::string>());
    std::vector<std::string> cells = {
        x["name"].get<std::string>() +
        (published ? " (" + x["paper_name"].get<std::string>() + ")" : "")};
    for (const Json& c : m["columns"]) {
      if (c["method"] == "paper") continue;
      std::string ours = "-";
      for (const Json& row : x["methods"])
        if (row["method"] == c["method"] && row.contains("dh"))
          ours = fixed(num(row["dh"], "hausdorff_relative"), 4);
      cells.push_back(ours);
      if (!c["paper_column"].get<std::string>().empty())
        cells.push_back(paper_value(t2, published, c["paper_column"], 4));
    }
    if (!schuller_measured) cells.push_back(paper_value(t2, published, schuller, 4));
    md += row(cells);
  }
  md += "\nThe paper's Table 2 also has Angle (" +
        paper_value(t2, paper_row(t2, "Angle"), "Weyrich et al. [20]", 4) +
        " for Weyrich et al.), a model the shared data does not hold. Its distances are 10-20% "
        "of the diagonal; the paper does not say how its reliefs were placed or scaled before "
        "they were compared, so ours (plaques of the same image and the same height, in the "
        "same pixel frame) cannot be compared with them in size.\n\n";

  cols = {"!model"};
  for (const Json& c : m["columns"]) cols.push_back(c["method"].get<std::string>());
  md += "**Appearance error**, mean degrees (median in brackets).\n\n" + header(cols);
  for (const Json& x : m["models"]) {
    std::vector<std::string> cells = {x["name"].get<std::string>()};
    for (const Json& c : m["columns"]) {
      std::string ours = "-";
      for (const Json& row : x["methods"])
        if (row["method"] == c["method"])
          ours = fixed(num(row["appearance_degrees"], "mean"), 1) + " (" +
                 fixed(num(row["appearance_degrees"], "median"), 1) + ")";
      cells.push_back(ours);
    }
    md += row(cells);
  }
  md += "\n";
  if (m.contains("fig11")) {
    std::string names, order;
    for (const Json& n : m["fig11"]["models"])
      names += (names.empty() ? "" : ", ") + n.get<std::string>();
    for (const Json& c : m["columns"])
      order += (order.empty() ? "" : ", ") + c["method"].get<std::string>();
    md += "**Fig. 11's analogue**: one row per model (" + names + "), one column per method (" +
          order + "), drawn from below at 55 degrees.\n\n" +
          image(m["fig11"]["picture"].get<std::string>(), 900) + "\n\n";
  }
}

}  // namespace

std::string markdown(const Json& r) {
  std::string md = "# basrelief: the paper's Section 5, measured\n\n";
  environment_section(r, md);
  md +=
      "Every number below comes from this run (report.json holds them all; runs/ holds the "
      "library's own report of each run) except those labelled as the paper's, which are "
      "quoted from its text.\n\n";
  const bool methods = r.contains("methods") && !r["methods"]["models"].empty();
  if (r["models_measured"].empty()) {
    md += "**Nothing was measured**: no model was found under `" +
          r["run"]["settings"]["data"].get<std::string>() + "/models`.\n\n";
    inputs_section(r, md);
    if (methods) methods_section(r, md);
    return md;
  }
  inputs_section(r, md);
  if (r.contains("levels") && !r["levels"].empty()) {
    levels_section(r, md);
    distance_section(r, md);
    size_section(r, md);
  }
  if (r.contains("fig3")) triangulation_section(r, md);
  if (r.contains("fig8")) style_section(r, md);
  if (r.contains("outline")) outline_section(r, md);
  if (methods) methods_section(r, md);
  return md;
}

}  // namespace paper
