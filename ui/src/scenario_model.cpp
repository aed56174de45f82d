#include "scenario_model.h"

#include <QFileInfo>
#include <QUndoCommand>
#include <charconv>
#include <cmath>

namespace quadtrack::ui {

namespace {
/// One transaction: the description before and after it.
class ChangeScenario : public QUndoCommand {
 public:
  ChangeScenario(ScenarioModel* m, Scenario before, Scenario after, QString paths, QString text,
                 int merge_id)
      : m_(m),
        before_(std::move(before)),
        after_(std::move(after)),
        paths_(std::move(paths)),
        merge_id_(merge_id) {
    setText(text);
  }
  void redo() override { m_->applyScenario(after_, paths_); }
  void undo() override { m_->applyScenario(before_, paths_); }
  int id() const override { return merge_id_ > 0 ? 0x5154 : -1; }
  bool mergeWith(const QUndoCommand* other) override {
    const auto* o = dynamic_cast<const ChangeScenario*>(other);
    if (!o || o->merge_id_ != merge_id_ || o->paths_ != paths_) return false;
    after_ = o->after_;
    setText(o->text());
    return true;
  }

 private:
  ScenarioModel* m_;
  Scenario before_, after_;
  QString paths_;
  int merge_id_;
};

/// A value as an undo text shows it: numbers to 6 significant digits.
QString shown(const std::string& value) {
  double v = 0;
  const char* first = value.data();
  const char* last = first + value.size();
  const auto r = std::from_chars(first, last, v);
  if (r.ec == std::errc() && r.ptr == last && std::isfinite(v))
    return QString::fromStdString(formatDisplay(v));
  return QString::fromStdString(value);
}

QString joined(const std::vector<std::string>& paths) {
  QStringList l;
  for (const auto& p : paths)
    l << QString::fromStdString(p);
  return l.join(QStringLiteral(", "));
}
}  // namespace

ScenarioModel::ScenarioModel(QObject* parent) : QObject(parent) {
  scenario_ = *preset("mpc-circle");
  connect(&undo_, &QUndoStack::cleanChanged, this, [this] { emit dirtyChanged(isDirty()); });
}

std::string ScenarioModel::valueText(const std::string& path) const {
  try {
    return paramText(scenario_, resolveParam(path));
  } catch (const InputError&) {
    return {};
  }
}

std::string ScenarioModel::displayText(const std::string& path) const {
  std::string text = valueText(path);
  if (text.size() >= 2 && text.front() == '"' && text.back() == '"')
    return text.substr(1, text.size() - 2);  // "none", a name
  try {
    const ParamRef r = resolveParam(path);
    if (r.spec->kind == ParamKind::kReal) {
      const double v = paramNumber(scenario_, r);
      if (std::isfinite(v)) return formatDisplay(v);
    }
  } catch (const InputError&) {
  }
  return text;
}

double ScenarioModel::number(const std::string& path) const {
  try {
    const ParamRef r = resolveParam(path);
    return r.spec->numeric() ? paramNumber(scenario_, r) : std::nan("");
  } catch (const InputError&) {
    return std::nan("");
  }
}

QString ScenarioModel::displayName() const {
  if (!file_.isEmpty()) return QFileInfo(file_).fileName();
  return QString::fromStdString(scenario_.name);
}

Issues ScenarioModel::check(const std::string& path, const std::string& value) const {
  try {
    applyChanges(scenario_, {{path, value}});
    return {};
  } catch (const InputError& e) {
    return e.issues();
  }
}

const ScenarioModel::Pending* ScenarioModel::pending(const std::string& path) const {
  const auto it = pending_.find(path);
  return it == pending_.end() ? nullptr : &it->second;
}

void ScenarioModel::dropPending(const std::string& path) {
  pending_.erase(path);
}

void ScenarioModel::recheckPending(const Scenario& s) {
  for (auto& [path, p] : pending_) {
    try {
      applyChanges(s, {{path, p.text}});
    } catch (const InputError& e) {
      p.issues = e.issues();  // still refused: say why against the new values
    }
  }
}

Issues ScenarioModel::edit(const std::string& path, const std::string& value, int merge_id) {
  std::vector<Assignment> with_pending = {{path, value}};
  std::vector<std::string> paths = {path};
  for (const auto& [p, pe] : pending_)
    if (p != path) {
      with_pending.push_back({p, pe.text});
      paths.push_back(p);
    }
  const QString text =
      QStringLiteral("Change %1 to %2").arg(QString::fromStdString(path), shown(value));
  // Pending edits are settled before the push: its change signal refreshes every editor.
  if (with_pending.size() > 1) {
    try {
      const Scenario after = applyChanges(scenario_, with_pending);
      pending_.clear();
      push(after, paths, text, 0);
      return {};
    } catch (const InputError&) {
      // The waiting values still do not fit: try this edit alone.
    }
  }
  try {
    const Scenario after = applyChanges(scenario_, {{path, value}});
    pending_.erase(path);
    recheckPending(after);
    push(after, {path}, text, merge_id);
    return {};
  } catch (const InputError& e) {
    pending_[path] = {value, e.issues()};
    return e.issues();
  }
}

Issues ScenarioModel::editMany(const std::vector<Assignment>& changes, const QString& text) {
  try {
    const Scenario after = applyChanges(scenario_, changes);
    std::vector<std::string> paths;
    for (const Assignment& a : changes) {
      paths.push_back(a.key);
      pending_.erase(a.key);
    }
    recheckPending(after);
    push(after, paths, text, 0);
    return {};
  } catch (const InputError& e) {
    return e.issues();
  }
}

void ScenarioModel::push(const Scenario& after, const std::vector<std::string>& paths,
                         const QString& text, int merge_id) {
  undo_.push(new ChangeScenario(this, scenario_, after, joined(paths), text, merge_id));
}

void ScenarioModel::applyScenario(const Scenario& s, const QString& paths) {
  scenario_ = s;
  emit changed(paths);
  emit dirtyChanged(isDirty());
}

void ScenarioModel::replace(const Scenario& s, const QString& file_path, bool dirty) {
  scenario_ = s;
  file_ = file_path;
  dirty_replaced_ = dirty;
  pending_.clear();
  undo_.clear();
  emit replaced();
  emit dirtyChanged(isDirty());
}

void ScenarioModel::markSaved(const QString& file_path) {
  file_ = file_path;
  dirty_replaced_ = false;
  undo_.setClean();
  emit dirtyChanged(isDirty());
}

}  // namespace quadtrack::ui
