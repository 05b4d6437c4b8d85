#include "report/report.hpp"

#include <cmath>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "report/aggregate_table.hpp"
#include "report/grid.hpp"
#include "report/plot.hpp"
#include "report/summary.hpp"
#include "report/table.hpp"

namespace cdacn::report {

namespace fs = std::filesystem;

namespace {

// Atomic (core/atomic_file.hpp): a failure never leaves a partial file under the name. The
// report folder is created here because the atomic write needs its directory to exist.
void write_text(const fs::path& path, const std::string& text) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (ec)
    throw Error("cannot create folder '" + path.parent_path().string() + "': " + ec.message());
  write_file_atomically(path, text);
}

}  // namespace

ReportResult make_report(const ReportOptions& o) {
  ReportResult r;
  if (o.grids.empty()) throw Error("report: no grid directory given");
  if (o.grids.size() > 1 && o.out.empty())
    throw Error("report: with " + std::to_string(o.grids.size()) +
                " grids, say where the report goes (--out DIR)");
  r.out = o.out.empty() ? o.grids.front() / "report" : o.out;
  const TableOptions& table = o.table;
  if (table.summary.last && *table.summary.last == 0)
    throw Error("report: the mean of the last 0 evaluations is undefined (--last must be >= 1)");
  if (table.summary.threshold && !std::isfinite(*table.summary.threshold))
    throw Error("report: the threshold must be a finite number");
  std::vector<Grid> scanned;
  std::string label;
  for (const fs::path& dir : o.grids) {
    scanned.push_back(scan_grid(dir, r.out, table.metric));
    label += (label.empty() ? "" : " + ") + dir.string();
  }
  Grid grid = merge_grids(std::move(scanned));
  r.notes = grid.notes;
  const std::vector<VariantSummary> summaries = summarize_grid(grid, r.notes, table.summary);
  const std::vector<Figure> figures = plan_figures(summaries, table.metric);
  const fs::path gnuplot = find_gnuplot(o.gnuplot);
  if (!(o.gnuplot_timeout > 0)) throw Error("report: the gnuplot time limit must be > 0 seconds");

  // Every file it would write, the most telling first (the error names the first that exists).
  std::vector<fs::path> planned = {r.out / "results.md"};
  for (const auto& f : figures) planned.push_back(r.out / (f.stem + ".png"));
  for (const auto& f : figures) planned.push_back(r.out / (f.stem + ".gp"));
  for (const auto& s : summaries) planned.push_back(r.out / data_file(s));
  const AggregateFigure aggregate = aggregate_figure(summaries, table.metric);
  const fs::path aggregate_png = r.out / (std::string(kAggregateStem) + ".png");
  const fs::path aggregate_gp = r.out / (std::string(kAggregateStem) + ".gp");
  if (!aggregate.data.empty())
    for (const fs::path& p : {aggregate_png, aggregate_gp, r.out / aggregate_data_file()})
      planned.push_back(p);
  std::error_code ec;
  if (!o.force)
    for (const fs::path& p : planned)
      if (fs::exists(p, ec))
        throw Error("'" + p.string() + "' already exists (use --force to overwrite it)");

  for (const auto& s : summaries) {
    write_text(r.out / data_file(s), data_text(s, table.metric));
    r.files.push_back(r.out / data_file(s));
  }
  // Writes a figure's script, runs gnuplot on it and checks its PNG.
  const auto draw = [&](const fs::path& script, const fs::path& png, const std::string& text) {
    write_text(script, text);
    r.files.push_back(script);
    fs::remove(png, ec);  // so a stale PNG cannot pass for a new one
    try {
      run_gnuplot(gnuplot, r.out, script.filename().string(), r.notes, o.gnuplot_timeout);
    } catch (const Error&) {
      fs::remove(png, ec);
      throw;
    }
    if (!fs::exists(png, ec) || fs::file_size(png, ec) == 0)
      throw Error("gnuplot ran on '" + script.string() + "' but wrote no '" + png.string() + "'");
    r.files.push_back(png);
    ++r.figures;
  };
  std::vector<FigureLink> links;
  for (const auto& f : figures) {
    const fs::path png = r.out / (f.stem + ".png");
    draw(r.out / (f.stem + ".gp"), png, gnuplot_script(f));
    links.push_back({f.group, f.title, png.filename().string()});
  }
  std::string aggregate_link;
  if (!aggregate.data.empty()) {
    write_text(r.out / aggregate_data_file(), aggregate.data);
    r.files.push_back(r.out / aggregate_data_file());
    draw(aggregate_gp, aggregate_png, aggregate.script);
    aggregate_link = aggregate_png.filename().string();
  }
  r.markdown = results_markdown(label, summaries, links, aggregate_link, table);
  write_text(r.out / "results.md", r.markdown);
  r.files.push_back(r.out / "results.md");
  return r;
}

}  // namespace cdacn::report
