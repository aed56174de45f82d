#pragma once
// The scenario being edited: the current description, its file, the unsaved mark and the undo
// stack. Every change is a transaction (parameters.h: all values applied, then validated once)
// and one QUndoCommand holding the description before and after; repeated edits of one value
// from one slider press merge into a single undo step (Tiled's ChangeValue::mergeWith).
//
// An edit that is refused stays *pending*: its editor keeps the typed text, marked with the
// reason, and the value joins the next transaction when the combination becomes valid (type
// hc = 25 with hp = 18, then hp = 30: both apply, as one step). Nothing typed is dropped
// silently.

#include <QObject>
#include <QString>
#include <QUndoStack>
#include <map>
#include <optional>
#include <vector>

#include "quadtrack/parameters.h"
#include "quadtrack/scenario.h"

namespace quadtrack::ui {

class ScenarioModel : public QObject {
  Q_OBJECT
 public:
  explicit ScenarioModel(QObject* parent = nullptr);

  const Scenario& scenario() const { return scenario_; }
  /// The value of a field element as text ("0.5", "none", "mpc"); empty for an unknown path.
  std::string valueText(const std::string& path) const;
  /// The same as people read it: numbers to at most 6 significant digits ("0.6", "226.781");
  /// integers, "none" and names as they are.
  std::string displayText(const std::string& path) const;
  /// The number of a numeric field element (NaN for an unknown path).
  double number(const std::string& path) const;

  QUndoStack* undoStack() { return &undo_; }
  bool isDirty() const { return !undo_.isClean() || dirty_replaced_; }
  const QString& filePath() const { return file_; }
  /// Preset name or file name, for the title bar.
  QString displayName() const;

  /// Checks an edit without applying it: empty when `value` (JSON text or bare word) is valid
  /// for `path`, else the issues naming the field, the value and the allowed range.
  Issues check(const std::string& path, const std::string& value) const;
  /// One field: validated with the pending edits of other fields (they join when the whole is
  /// valid), else alone. When valid, pushes one undoable step; `merge_id` > 0 merges
  /// consecutive edits with the same id and path (one slider press). When refused, the edit
  /// stays pending and its issues are returned.
  Issues edit(const std::string& path, const std::string& value, int merge_id = 0);
  /// Several fields as one transaction and one undo step named `text` (Apply best, Load
  /// point). All or nothing: returns the issues and changes nothing when refused.
  Issues editMany(const std::vector<Assignment>& changes, const QString& text);

  struct Pending {
    std::string text;  ///< as typed
    Issues issues;     ///< why it is not applied (against the current values)
  };
  /// The refused edit waiting at `path`, if any.
  const Pending* pending(const std::string& path) const;
  /// Forgets a refused edit (the user typed the current value again).
  void dropPending(const std::string& path);
  bool hasPending() const { return !pending_.empty(); }

  /// Replaces the whole scenario (preset pick, file open): clears the undo history and every
  /// pending edit.
  void replace(const Scenario& s, const QString& file_path, bool dirty = false);
  /// Marks the current state as saved to `file_path`.
  void markSaved(const QString& file_path);

  /// The edit the gesture in progress would make next (the slider moved on by the same step,
  /// the same arrow key again): set by an editor around its own edit, so that the window can
  /// fly the next what-if run ahead (flight_ahead.h). Only a hint: nothing is applied.
  void setNextEditHint(std::optional<Assignment> hint) { next_hint_ = std::move(hint); }
  const std::optional<Assignment>& nextEditHint() const { return next_hint_; }

  /// Sets the description without the undo stack (used by the undo commands); `paths` names
  /// what changed.
  void applyScenario(const Scenario& s, const QString& paths);

 signals:
  /// Values changed (through an edit, undo or redo); `path` lists them, comma-separated.
  void changed(const QString& path);
  /// The whole scenario was replaced.
  void replaced();
  void dirtyChanged(bool dirty);

 private:
  void push(const Scenario& after, const std::vector<std::string>& paths, const QString& text,
            int merge_id);
  void recheckPending(const Scenario& s);
  Scenario scenario_;
  QString file_;
  bool dirty_replaced_ = false;
  std::map<std::string, Pending> pending_;
  std::optional<Assignment> next_hint_;
  QUndoStack undo_;
};

}  // namespace quadtrack::ui
