#include "compare_panel.h"

#include <QHBoxLayout>
#include <QHeaderView>
#include <QVBoxLayout>
#include <algorithm>

#include "quadtrack/output.h"
#include "quadtrack/run_history.h"

namespace quadtrack::ui {

namespace {
QString num(double v, int prec = 4) {
  return QString::number(v, 'g', prec);
}
}  // namespace

std::string pinnedRunsToCsv(const std::vector<PinnedRun>& runs) {
  std::vector<NamedSamples> named;
  for (const PinnedRun& r : runs)
    named.push_back({r.name.toStdString(), &r.samples});
  return runsSideBySideCsv(named);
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
      QStringList d;
      for (const std::string& t : differingParameters(*baseline, r->scenario))
        d << QString::fromStdString(t).replace(QStringLiteral(" -> "), QStringLiteral(" → "));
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
