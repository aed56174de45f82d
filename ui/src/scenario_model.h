#pragma once
// The scenario being edited: the current description, its file, the unsaved mark and the undo
// stack. Every edit goes through a QUndoCommand; repeated edits of one value from one slider
// drag merge into a single undo step (Tiled's ChangeValue::mergeWith).

#include <QObject>
#include <QString>
#include <QUndoStack>
#include <nlohmann/json.hpp>

#include "quadtrack/scenario.h"

namespace quadtrack::ui {

class ScenarioModel : public QObject {
  Q_OBJECT
 public:
  explicit ScenarioModel(QObject* parent = nullptr);

  const Scenario& scenario() const { return scenario_; }
  /// The scenario as JSON (cached), for editors that read values by path.
  const nlohmann::json& json() const { return json_; }
  /// Value at a JSON path like "mpc.Q_xy[2]" (null when absent).
  nlohmann::json valueAt(const std::string& path) const;

  QUndoStack* undoStack() { return &undo_; }
  bool isDirty() const { return !undo_.isClean() || dirty_replaced_; }
  const QString& filePath() const { return file_; }
  /// Preset name or file name, for the title bar.
  QString displayName() const;

  /// Checks an edit without applying it: empty when `value` (JSON text or bare word) is valid
  /// for `path`, else the issues naming the field, the value and the allowed range.
  Issues check(const std::string& path, const std::string& value) const;
  /// Validates and, when valid, pushes an undoable edit. `merge_id` > 0 merges consecutive edits
  /// with the same id and path (one slider drag). Returns the issues when refused.
  Issues edit(const std::string& path, const std::string& value, int merge_id = 0);

  /// Replaces the whole scenario (preset pick, file open): clears the undo history.
  void replace(const Scenario& s, const QString& file_path, bool dirty = false);
  /// Marks the current state as saved to `file_path`.
  void markSaved(const QString& file_path);

  /// Applies a value without the undo stack (used by the undo commands).
  void applyValue(const std::string& path, const std::string& value);

 signals:
  /// A value changed (through an edit, undo or redo).
  void changed(const QString& path);
  /// The whole scenario was replaced.
  void replaced();
  void dirtyChanged(bool dirty);

 private:
  void refreshJson();
  Scenario scenario_;
  nlohmann::json json_;
  QString file_;
  QString preset_;
  bool dirty_replaced_ = false;
  QUndoStack undo_;
};

}  // namespace quadtrack::ui
