#pragma once
// The signal browser: every signal of the catalog (quadtrack/signals.h), grouped (position,
// velocity, attitude, Euler rates, references, rotor speeds, U1..U4, errors), ticked into the
// selected plot or dragged onto any plot; the list of plots above it adds, removes, renames
// (double-click) and moves plots, and restores the thesis's four. It edits the PlotPanel's
// arrangement and follows it; the window saves the arrangement with its state.

#include <QListWidget>
#include <QPushButton>
#include <QTreeWidget>
#include <QWidget>

#include "plot_panel.h"

namespace quadtrack::ui {

/// The signal tree: drags a signal's catalog key (kSignalMime).
class SignalTree : public QTreeWidget {
  Q_OBJECT
 public:
  explicit SignalTree(QWidget* parent = nullptr);

 protected:
  QStringList mimeTypes() const override;
  QMimeData* mimeData(const QList<QTreeWidgetItem*>& items) const override;
};

class SignalBrowser : public QWidget {
  Q_OBJECT
 public:
  explicit SignalBrowser(PlotPanel* plots, QWidget* parent = nullptr);

  /// The plot the ticks edit (its row in the list).
  int selectedPlot() const;
  void selectPlot(int i);
  /// The tree item of a signal (its check state: shown in the selected plot).
  QTreeWidgetItem* item(const QString& key) const;
  QListWidget* plotList() { return list_; }
  QTreeWidget* tree() { return tree_; }
  QPushButton* addButton() { return add_; }
  QPushButton* removeButton() { return remove_; }
  QPushButton* upButton() { return up_; }
  QPushButton* downButton() { return down_; }
  QPushButton* defaultsButton() { return defaults_; }

 private:
  /// Re-reads the arrangement: the plot list and the ticks of the selected plot.
  void refresh();
  void refreshTicks();

  PlotPanel* plots_;
  QListWidget* list_;
  SignalTree* tree_;
  QPushButton *add_, *remove_, *up_, *down_, *defaults_;
  bool updating_ = false;
};

}  // namespace quadtrack::ui
