#include "scenario_model.h"

#include <QFileInfo>
#include <QUndoCommand>

namespace quadtrack::ui {

namespace {
class ChangeValue : public QUndoCommand {
 public:
  ChangeValue(ScenarioModel* m, std::string path, std::string before, std::string after,
              int merge_id)
      : m_(m),
        path_(std::move(path)),
        before_(std::move(before)),
        after_(std::move(after)),
        merge_id_(merge_id) {
    setText(QStringLiteral("Change %1").arg(QString::fromStdString(path_)));
  }
  void redo() override { m_->applyValue(path_, after_); }
  void undo() override { m_->applyValue(path_, before_); }
  int id() const override { return merge_id_ > 0 ? 0x5154 : -1; }
  bool mergeWith(const QUndoCommand* other) override {
    const auto* o = dynamic_cast<const ChangeValue*>(other);
    if (!o || o->merge_id_ != merge_id_ || o->path_ != path_) return false;
    after_ = o->after_;
    return true;
  }

 private:
  ScenarioModel* m_;
  std::string path_, before_, after_;
  int merge_id_;
};
}  // namespace

ScenarioModel::ScenarioModel(QObject* parent) : QObject(parent) {
  scenario_ = *preset("mpc-circle");
  preset_ = QStringLiteral("mpc-circle");
  refreshJson();
  connect(&undo_, &QUndoStack::cleanChanged, this, [this] { emit dirtyChanged(isDirty()); });
}

void ScenarioModel::refreshJson() {
  json_ = nlohmann::json::parse(scenarioToJson(scenario_));
}

nlohmann::json ScenarioModel::valueAt(const std::string& path) const {
  const nlohmann::json* node = &json_;
  std::size_t pos = 0;
  while (pos <= path.size()) {
    const std::size_t dot = path.find('.', pos);
    std::string part = path.substr(pos, dot == std::string::npos ? std::string::npos : dot - pos);
    int index = -1;
    const auto br = part.find('[');
    if (br != std::string::npos) {
      index = std::stoi(part.substr(br + 1));
      part = part.substr(0, br);
    }
    if (!node->is_object() || !node->contains(part)) return nullptr;
    node = &(*node)[part];
    if (index >= 0) {
      if (!node->is_array() || index >= static_cast<int>(node->size())) return nullptr;
      node = &(*node)[static_cast<std::size_t>(index)];
    }
    if (dot == std::string::npos) break;
    pos = dot + 1;
  }
  return *node;
}

QString ScenarioModel::displayName() const {
  if (!file_.isEmpty()) return QFileInfo(file_).fileName();
  return QString::fromStdString(scenario_.name);
}

Issues ScenarioModel::check(const std::string& path, const std::string& value) const {
  try {
    applyOverride(scenario_, path + "=" + value);
    return {};
  } catch (const InputError& e) {
    return e.issues();
  }
}

Issues ScenarioModel::edit(const std::string& path, const std::string& value, int merge_id) {
  Issues issues = check(path, value);
  if (!issues.empty()) return issues;
  const nlohmann::json before = valueAt(path);
  undo_.push(new ChangeValue(this, path, before.dump(), value, merge_id));
  return {};
}

void ScenarioModel::applyValue(const std::string& path, const std::string& value) {
  scenario_ = applyOverride(scenario_, path + "=" + value);  // validated when pushed
  refreshJson();
  emit changed(QString::fromStdString(path));
  emit dirtyChanged(isDirty());
}

void ScenarioModel::replace(const Scenario& s, const QString& file_path, bool dirty) {
  scenario_ = s;
  file_ = file_path;
  dirty_replaced_ = dirty;
  refreshJson();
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
