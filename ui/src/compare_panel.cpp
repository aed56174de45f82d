#include "compare_panel.h"

#include <QHBoxLayout>
#include <QHeaderView>
#include <QVBoxLayout>
#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>

#include "quadtrack/output.h"

namespace quadtrack::ui {

namespace {
void flatten(const nlohmann::json& j, const std::string& prefix,
             std::map<std::string, std::string>& out) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it)
      flatten(it.value(), prefix.empty() ? it.key() : prefix + "." + it.key(), out);
  } else if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i)
      flatten(j[i], prefix + "[" + std::to_string(i) + "]", out);
  } else {
    out[prefix] = j.is_number() ? formatNumber(j.get<double>()) : j.dump();
  }
}
QString num(double v, int prec = 4) {
  return QString::number(v, 'g', prec);
}
}  // namespace

QStringList differingParameters(const Scenario& baseline, const Scenario& other) {
  std::map<std::string, std::string> a, b;
  flatten(nlohmann::json::parse(scenarioToJson(baseline)), "", a);
  flatten(nlohmann::json::parse(scenarioToJson(other)), "", b);
  QStringList out;
  for (const auto& [k, v] : b) {
    if (k == "name" || k == "description") continue;
    const auto it = a.find(k);
    if (it == a.end() || it->second != v)
      out << QStringLiteral("%1: %2 → %3")
                 .arg(QString::fromStdString(k),
                      QString::fromStdString(it == a.end() ? "" : it->second),
                      QString::fromStdString(v));
  }
  return out;
}

std::string pinnedRunsToCsv(const std::vector<PinnedRun>& runs) {
  std::vector<std::vector<std::string>> lines(runs.size());
  std::size_t rows = 0;
  for (std::size_t r = 0; r < runs.size(); ++r) {
    const std::string csv = samplesToCsv(runs[r].samples);
    std::size_t pos = 0;
    while (pos < csv.size()) {
      const std::size_t nl = csv.find('\n', pos);
      lines[r].push_back(csv.substr(pos, nl - pos));
      pos = nl + 1;
    }
    rows = std::max(rows, lines[r].size());
  }
  const std::string header = csvHeader();
  const std::string empty_row(std::count(header.begin(), header.end(), ','), ',');  // blank cells
  std::string out;
  for (std::size_t i = 0; i < rows; ++i) {
    for (std::size_t r = 0; r < runs.size(); ++r) {
      if (r) out += ',';
      if (i == 0) {
        // Header: every column prefixed by the run's name.
        const std::string name = runs[r].name.toStdString();
        std::string h = csvHeader(), pref;
        std::size_t p = 0;
        while (true) {
          const std::size_t c = h.find(',', p);
          pref += (p ? "," : "") + name + "." + h.substr(p, c == std::string::npos ? c : c - p);
          if (c == std::string::npos) break;
          p = c + 1;
        }
        out += pref;
      } else {
        out += i < lines[r].size() ? lines[r][i] : empty_row;
      }
    }
    out += '\n';
  }
  return out;
}

ComparePanel::ComparePanel(QWidget* parent) : QWidget(parent) {
  auto* lay = new QVBoxLayout(this);
  lay->setContentsMargins(2, 2, 2, 2);
  auto* row = new QHBoxLayout;
  auto* pin = new QPushButton(tr("Pin current run"), this);
  auto* remove = new QPushButton(tr("Unpin last"), this);
  auto* clear = new QPushButton(tr("Clear pins"), this);
  auto* exp = new QPushButton(tr("Export pinned (CSV)…"), this);
  for (QPushButton* b : {pin, remove, clear, exp})
    row->addWidget(b);
  row->addStretch(1);
  lay->addLayout(row);
  table_ = new QTableWidget(0, kColumns, this);
  table_->setObjectName(QStringLiteral("compareTable"));
  table_->setHorizontalHeaderLabels(
      {tr("Run"), tr("Axis"), tr("RMSE"), tr("Max error"), tr("Overshoot %"), tr("Settling 2% [s]"),
       tr("SSE (5.1)"), tr("Control effort"), tr("Rotor-limit hits"), tr("Differs from baseline")});
  table_->horizontalHeader()->setSectionResizeMode(kDiffers, QHeaderView::Stretch);
  table_->verticalHeader()->hide();
  table_->setEditTriggers(QAbstractItemView::NoEditTriggers);
  lay->addWidget(table_);
  connect(pin, &QPushButton::clicked, this, &ComparePanel::pinRequested);
  connect(remove, &QPushButton::clicked, this, &ComparePanel::removeLastRequested);
  connect(clear, &QPushButton::clicked, this, &ComparePanel::clearRequested);
  connect(exp, &QPushButton::clicked, this, &ComparePanel::exportRequested);
}

void ComparePanel::show(const PinnedRun* current, const std::vector<PinnedRun>& pinned) {
  std::vector<const PinnedRun*> runs;
  if (current) runs.push_back(current);
  for (const PinnedRun& p : pinned)
    runs.push_back(&p);
  int rows = 0;
  for (const PinnedRun* r : runs)
    rows += std::max<int>(1, static_cast<int>(r->summary.axes.size()));
  table_->setRowCount(rows);
  int row = 0;
  const Scenario* baseline = pinned.empty() ? nullptr : &pinned.front().scenario;
  for (const PinnedRun* r : runs) {
    QString diff;
    if (baseline && r != &pinned.front()) {
      const QStringList d = differingParameters(*baseline, r->scenario);
      diff = d.isEmpty() ? tr("(same parameters)") : d.join(QStringLiteral("; "));
    } else if (baseline) {
      diff = tr("(baseline)");
    }
    const int n = std::max<int>(1, static_cast<int>(r->summary.axes.size()));
    for (int a = 0; a < n; ++a, ++row) {
      auto set = [&](int col, const QString& text) {
        auto* item = new QTableWidgetItem(text);
        if (col == kRun) item->setForeground(r->color);
        table_->setItem(row, col, item);
      };
      set(kRun, r->name);
      set(kEffort, num(r->summary.control_effort));
      set(kRotorHits, QString::number(r->rotor_hits));
      set(kDiffers, diff);
      if (r->summary.axes.empty()) continue;
      const AxisMetrics& m = r->summary.axes[a];
      set(kAxis, QString::fromStdString(m.axis));
      set(kRmse, num(m.rmse));
      set(kMaxError, num(m.max_abs_error));
      set(kOvershoot, m.overshoot_pct ? num(*m.overshoot_pct) : QStringLiteral("—"));
      set(kSettling, m.settling_time_s ? num(*m.settling_time_s) : QStringLiteral("—"));
      set(kSse, num(m.sse, 6));
    }
  }
}

}  // namespace quadtrack::ui
