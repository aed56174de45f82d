#include "signal_browser.h"

#include <QGridLayout>
#include <QHeaderView>
#include <QLabel>
#include <QMimeData>
#include <QScopedValueRollback>
#include <QSignalBlocker>
#include <QVBoxLayout>

#include "quadtrack/output.h"

namespace quadtrack::ui {

SignalTree::SignalTree(QWidget* parent) : QTreeWidget(parent) {
  setDragEnabled(true);
  setDragDropMode(QAbstractItemView::DragOnly);
  setSelectionMode(QAbstractItemView::SingleSelection);
}

QStringList SignalTree::mimeTypes() const {
  return {QString::fromLatin1(kSignalMime)};
}

QMimeData* SignalTree::mimeData(const QList<QTreeWidgetItem*>& items) const {
  if (items.isEmpty() || items.front()->data(0, Qt::UserRole).toString().isEmpty())
    return nullptr;  // a group header: nothing to drag
  auto* m = new QMimeData;
  const QString key = items.front()->data(0, Qt::UserRole).toString();
  m->setData(QString::fromLatin1(kSignalMime), key.toUtf8());
  m->setText(key);
  return m;
}

SignalBrowser::SignalBrowser(PlotPanel* plots, QWidget* parent) : QWidget(parent), plots_(plots) {
  auto* v = new QVBoxLayout(this);
  v->setContentsMargins(4, 4, 4, 4);
  auto* hint = new QLabel(tr("Plots (double-click to rename):"), this);
  v->addWidget(hint);
  list_ = new QListWidget(this);
  list_->setObjectName(QStringLiteral("plotList"));
  list_->setMaximumHeight(130);
  v->addWidget(list_);
  auto* buttons = new QGridLayout;  // two rows: the dock stays as narrow as the editors
  add_ = new QPushButton(tr("Add"), this);
  add_->setToolTip(tr("Add an empty plot at the end (then tick or drag signals into it)"));
  remove_ = new QPushButton(tr("Remove"), this);
  remove_->setToolTip(tr("Remove the selected plot"));
  up_ = new QPushButton(tr("Up"), this);
  up_->setToolTip(tr("Move the selected plot earlier (plots are laid out two per row)"));
  down_ = new QPushButton(tr("Down"), this);
  down_->setToolTip(tr("Move the selected plot later"));
  defaults_ = new QPushButton(tr("Thesis"), this);
  defaults_->setToolTip(tr("Restore the thesis's four plots"));
  int n = 0;
  for (QPushButton* b : {add_, remove_, defaults_, up_, down_}) {
    b->setAutoDefault(false);
    buttons->addWidget(b, n / 3, n % 3);
    ++n;
  }
  v->addLayout(buttons);
  v->addWidget(new QLabel(tr("Signals (tick into the selected plot, or drag onto any):"), this));
  tree_ = new SignalTree(this);
  tree_->setObjectName(QStringLiteral("signalTree"));
  tree_->setColumnCount(2);
  tree_->setHeaderLabels({tr("Signal"), tr("Unit")});
  tree_->header()->setSectionResizeMode(0, QHeaderView::Stretch);
  tree_->header()->setSectionResizeMode(1, QHeaderView::ResizeToContents);
  tree_->header()->setStretchLastSection(false);
  const std::string csv_columns = std::string(",") + csvHeader() + ",";
  QTreeWidgetItem* group = nullptr;
  for (const SignalInfo& s : signalCatalog()) {
    const QString g = QString::fromUtf8(s.group);
    if (!group || group->text(0) != g) {
      group = new QTreeWidgetItem(tree_, {g});
      group->setFlags(Qt::ItemIsEnabled);
      group->setExpanded(true);
    }
    auto* it = new QTreeWidgetItem(group, {QString::fromUtf8(s.label), QString::fromUtf8(s.unit)});
    it->setData(0, Qt::UserRole, QString::fromLatin1(s.key));
    it->setFlags(Qt::ItemIsEnabled | Qt::ItemIsSelectable | Qt::ItemIsUserCheckable |
                 Qt::ItemIsDragEnabled);
    it->setCheckState(0, Qt::Unchecked);
    const bool in_csv = csv_columns.find("," + std::string(s.key) + ",") != std::string::npos;
    it->setToolTip(0, tr("%1 [%2]: %3")
                          .arg(QString::fromLatin1(s.key), QString::fromUtf8(s.unit),
                               in_csv ? tr("CSV column") : tr("derived from the CSV columns")));
  }
  v->addWidget(tree_, 1);

  connect(plots_, &PlotPanel::plotsChanged, this, &SignalBrowser::refresh);
  // The unit column says what the plots show: angles in degrees when the View says so.
  auto units = [this](bool degrees) {
    for (int g = 0; g < tree_->topLevelItemCount(); ++g)
      for (int k = 0; k < tree_->topLevelItem(g)->childCount(); ++k) {
        QTreeWidgetItem* it = tree_->topLevelItem(g)->child(k);
        const SignalInfo* info = findSignal(it->data(0, Qt::UserRole).toString().toStdString());
        QString unit = QString::fromUtf8(info->unit);
        if (degrees && info->kind == SignalKind::kAngle) unit = QStringLiteral("deg");
        if (degrees && info->kind == SignalKind::kAngularRate) unit = QStringLiteral("deg/s");
        const QScopedValueRollback guard(updating_, true);
        it->setText(1, unit);
      }
  };
  connect(plots_, &PlotPanel::anglesInDegreesChanged, this, units);
  units(plots_->anglesInDegrees());
  connect(list_, &QListWidget::currentRowChanged, this, [this] { refreshTicks(); });
  connect(list_, &QListWidget::itemChanged, this, [this](QListWidgetItem* it) {
    if (updating_) return;
    // Applied after the edit returns: the new arrangement rebuilds the list (and this item).
    const int i = list_->row(it);
    const QString title = it->text().trimmed();
    QMetaObject::invokeMethod(
        this,
        [this, i, title] {
          auto specs = plots_->plots();
          if (i < 0 || i >= static_cast<int>(specs.size())) return;
          if (title == PlotPanel::titleOf(specs[i])) return;  // not renamed
          specs[i].title = title;
          plots_->setPlots(specs);
          selectPlot(i);
        },
        Qt::QueuedConnection);
  });
  connect(tree_, &QTreeWidget::itemChanged, this, [this](QTreeWidgetItem* it, int column) {
    if (updating_ || column != 0) return;
    const QString key = it->data(0, Qt::UserRole).toString();
    if (key.isEmpty()) return;
    const int plot = selectedPlot();
    plots_->setSignalShown(plot, key, it->checkState(0) == Qt::Checked);
    selectPlot(plot);
  });
  connect(add_, &QPushButton::clicked, this, [this] {
    plots_->addPlot({});
    selectPlot(static_cast<int>(plots_->plots().size()) - 1);
  });
  connect(remove_, &QPushButton::clicked, this, [this] {
    const int i = selectedPlot();
    plots_->removePlot(i);
    selectPlot(std::min(i, static_cast<int>(plots_->plots().size()) - 1));
  });
  connect(up_, &QPushButton::clicked, this, [this] {
    const int i = selectedPlot();
    plots_->movePlot(i, i - 1);
    selectPlot(std::max(0, i - 1));
  });
  connect(down_, &QPushButton::clicked, this, [this] {
    const int i = selectedPlot();
    const int last = static_cast<int>(plots_->plots().size()) - 1;
    plots_->movePlot(i, i + 1);
    selectPlot(std::min(last, i + 1));
  });
  connect(defaults_, &QPushButton::clicked, this, [this] {
    plots_->setPlots(PlotPanel::thesisPlots());
    selectPlot(0);
  });
  refresh();
  selectPlot(0);
}

int SignalBrowser::selectedPlot() const {
  return std::max(0, list_->currentRow());
}

void SignalBrowser::selectPlot(int i) {
  list_->setCurrentRow(std::clamp(i, 0, std::max(0, list_->count() - 1)));
  refreshTicks();
}

QTreeWidgetItem* SignalBrowser::item(const QString& key) const {
  for (int g = 0; g < tree_->topLevelItemCount(); ++g) {
    QTreeWidgetItem* group = tree_->topLevelItem(g);
    for (int k = 0; k < group->childCount(); ++k)
      if (group->child(k)->data(0, Qt::UserRole).toString() == key) return group->child(k);
  }
  return nullptr;
}

void SignalBrowser::refresh() {
  const int keep = selectedPlot();
  {
    // Rebuilt silently: inserting the first row makes it current, which must not re-enter.
    const QSignalBlocker block(list_);
    list_->clear();
    const auto& specs = plots_->plots();
    for (const PlotSpec& p : specs) {
      auto* it = new QListWidgetItem(PlotPanel::titleOf(p), list_);
      it->setFlags(it->flags() | Qt::ItemIsEditable);
      it->setToolTip(p.signal_keys.join(QStringLiteral(", ")));
    }
    list_->setCurrentRow(std::clamp(keep, 0, std::max(0, list_->count() - 1)));
  }
  remove_->setEnabled(plots_->plots().size() > 1);
  refreshTicks();
}

void SignalBrowser::refreshTicks() {
  const int i = selectedPlot();
  const auto& specs = plots_->plots();
  const QStringList keys =
      i < static_cast<int>(specs.size()) ? specs[i].signal_keys : QStringList{};
  const QScopedValueRollback guard(updating_, true);
  for (int g = 0; g < tree_->topLevelItemCount(); ++g) {
    QTreeWidgetItem* group = tree_->topLevelItem(g);
    for (int k = 0; k < group->childCount(); ++k) {
      QTreeWidgetItem* it = group->child(k);
      it->setCheckState(
          0, keys.contains(it->data(0, Qt::UserRole).toString()) ? Qt::Checked : Qt::Unchecked);
    }
  }
  up_->setEnabled(i > 0);
  down_->setEnabled(i + 1 < static_cast<int>(specs.size()));
}

}  // namespace quadtrack::ui
