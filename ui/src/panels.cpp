#include "panels.h"

#include <QHBoxLayout>
#include <QSignalBlocker>
#include <QVBoxLayout>
#include <cmath>

namespace quadtrack::ui {

namespace {
QString q(const char* s) {
  return QString::fromUtf8(s);
}
NumberSpec num(std::string path, const char* label, const char* unit, double lo, double hi,
               bool log = false, const char* help = "") {
  NumberSpec s;
  s.path = std::move(path);
  s.label = q(label);
  s.unit = q(unit);
  s.slider_min = lo;
  s.slider_max = hi;
  s.log_scale = log;
  s.help = q(help);
  return s;
}
NumberSpec integer(std::string path, const char* label, double lo, double hi, const char* help) {
  NumberSpec s = num(std::move(path), label, "", lo, hi, false, help);
  s.integer = true;
  return s;
}
NumberSpec noneAllowed(NumberSpec s) {
  s.allow_none = true;
  return s;
}
const char* kAxes3[] = {"x", "y", "z"};
const char* kEuler3[] = {"φ", "θ", "ψ"};
}  // namespace

EditorPanel::EditorPanel(ScenarioModel* model, QWidget* parent)
    : QScrollArea(parent), model_(model) {
  body_ = new QWidget(this);
  new QVBoxLayout(body_);
  setWidget(body_);
  setWidgetResizable(true);
  setMinimumWidth(330);
}

QGroupBox* EditorPanel::addGroup(const QString& title) {
  auto* g = new QGroupBox(title, body_);
  auto* form = new QFormLayout(g);
  form->setFieldGrowthPolicy(QFormLayout::AllNonFixedFieldsGrow);
  static_cast<QVBoxLayout*>(body_->layout())->addWidget(g);
  return g;
}

NumberEditor* EditorPanel::addNumber(QGroupBox* group, NumberSpec spec) {
  const QString label = spec.label;
  auto* e = new NumberEditor(model_, std::move(spec), group);
  static_cast<QFormLayout*>(group->layout())->addRow(label, e);
  numbers_.push_back(e);
  return e;
}

ChoiceEditor* EditorPanel::addChoice(QGroupBox* group, const std::string& path,
                                     const QString& label,
                                     std::vector<std::pair<QString, std::string>> options) {
  auto* c = new ChoiceEditor(model_, path, label, std::move(options), group);
  static_cast<QFormLayout*>(group->layout())->addRow(label, c);
  choices_.push_back(c);
  return c;
}

NumberEditor* EditorPanel::editor(const std::string& path) const {
  for (NumberEditor* e : numbers_)
    if (e->spec().path == path) return e;
  return nullptr;
}

void EditorPanel::refreshAll() {
  for (NumberEditor* e : numbers_)
    e->refresh();
  for (ChoiceEditor* c : choices_)
    c->refresh();
  updateVisibility();
}

// ---------------------------------------------------------------------------------------------

ScenarioPanel::ScenarioPanel(ScenarioModel* model, QWidget* parent) : EditorPanel(model, parent) {
  auto* top = new QGroupBox(tr("Scenario"), body_);
  auto* tl = new QVBoxLayout(top);
  presets_ = new QComboBox(top);
  presets_->setObjectName(QStringLiteral("presetCombo"));
  for (const auto& n : presetNames())
    presets_->addItem(QString::fromStdString(n));
  presets_->setToolTip(tr("Bundled thesis experiments (resources/scenarios/)"));
  auto* row = new QHBoxLayout;
  auto* open = new QPushButton(tr("Open…"), top);
  auto* save = new QPushButton(tr("Save…"), top);
  row->addWidget(presets_, 1);
  row->addWidget(open);
  row->addWidget(save);
  tl->addLayout(row);
  description_ = new QLabel(top);
  description_->setWordWrap(true);
  description_->setStyleSheet(QStringLiteral("color: #555;"));
  tl->addWidget(description_);
  static_cast<QVBoxLayout*>(body_->layout())->addWidget(top);
  connect(presets_, &QComboBox::activated, this,
          [this](int i) { emit presetChosen(presets_->itemText(i)); });
  connect(open, &QPushButton::clicked, this, &ScenarioPanel::openRequested);
  connect(save, &QPushButton::clicked, this, &ScenarioPanel::saveRequested);

  QGroupBox* run = addGroup(tr("Run"));
  addChoice(run, "controller", tr("Controller"),
            {{tr("E-SSPC + PD attitude (§4.2)"), "mpc"},
             {tr("PID set point (§3, §5.2)"), "pid"},
             {tr("Open loop (§5.1)"), "open_loop"}});
  addNumber(run, num("duration", "Duration", "s", 0.5, 3600, true, "Simulated time."));
  addNumber(run,
            num("log_interval", "Log interval", "s", 0.001, 1, true,
                "Spacing of the plotted and exported rows; a multiple of the controller period."));

  reference_ = addGroup(tr("Reference"));
  addChoice(reference_, "reference.type", tr("Type"),
            {{tr("Set point"), "setpoint"},
             {tr("Circle (§5.3.2.1)"), "circle"},
             {tr("Helix (§5.3.2.2)"), "helix"}});
  setpoint_ = addGroup(tr("Set point"));
  for (int i = 0; i < 3; ++i)
    addNumber(setpoint_, num("reference.setpoint.position[" + std::to_string(i) + "]",
                             (std::string("Target ") + kAxes3[i]).c_str(), "m", -20, 20));
  for (int i = 0; i < 3; ++i)
    addNumber(setpoint_, num("reference.setpoint.euler[" + std::to_string(i) + "]",
                             (std::string("Target ") + kEuler3[i]).c_str(), "rad", -1.5, 1.5, false,
                             "PID runs track all three angles; the MPC uses ψ as ψ_r."));
  circle_ = addGroup(tr("Circle: x = r cos ωt, y = r sin ωt, z = z̄ − a cos ωt"));
  addNumber(circle_, num("reference.circle.radius", "Radius r", "m", 0, 5));
  addNumber(circle_, num("reference.circle.period", "Period 2π/ω", "s", 1, 200, true));
  addNumber(circle_, num("reference.circle.z_mean", "Mean height z̄", "m", 0, 20));
  addNumber(circle_, num("reference.circle.z_amplitude", "Height amplitude a", "m", -10, 10));
  addNumber(circle_, num("reference.circle.center[0]", "Centre x", "m", -10, 10));
  addNumber(circle_, num("reference.circle.center[1]", "Centre y", "m", -10, 10));
  addNumber(circle_, num("reference.circle.yaw", "Yaw ψ_r", "rad", -3.14, 3.14));
  helix_ = addGroup(tr("Helix: x = r cos ωt, y = r sin ωt, z = z0 + c t"));
  addNumber(helix_, num("reference.helix.radius", "Radius r", "m", 0, 5));
  addNumber(helix_, num("reference.helix.period", "Period 2π/ω", "s", 1, 200, true));
  addNumber(helix_, num("reference.helix.z_start", "Start height z0", "m", 0, 20));
  addNumber(helix_, num("reference.helix.climb_rate", "Climb rate c", "m/s", -1, 1));
  addNumber(helix_, num("reference.helix.center[0]", "Centre x", "m", -10, 10));
  addNumber(helix_, num("reference.helix.center[1]", "Centre y", "m", -10, 10));
  addNumber(helix_, num("reference.helix.yaw", "Yaw ψ_r", "rad", -3.14, 3.14));

  open_loop_ = addGroup(tr("Open-loop rotor speeds"));
  for (int i = 0; i < 4; ++i)
    addNumber(open_loop_, num("open_loop.omega[" + std::to_string(i) + "]",
                              ("Ω" + std::to_string(i + 1)).c_str(), "rad/s", 150, 300));

  QGroupBox* init = addGroup(tr("Initial state"));
  for (int i = 0; i < 3; ++i)
    addNumber(init, num("initial_state.position[" + std::to_string(i) + "]",
                        (std::string("Position ") + kAxes3[i]).c_str(), "m", -20, 20));
  for (int i = 0; i < 3; ++i)
    addNumber(init, num("initial_state.velocity[" + std::to_string(i) + "]",
                        (std::string("Velocity ") + kAxes3[i]).c_str(), "m/s", -5, 5));
  for (int i = 0; i < 3; ++i)
    addNumber(init, num("initial_state.euler[" + std::to_string(i) + "]",
                        (std::string("Angle ") + kEuler3[i]).c_str(), "rad", -1, 1));
  static_cast<QVBoxLayout*>(body_->layout())->addStretch(1);
  refreshAll();
}

void ScenarioPanel::refreshAll() {
  EditorPanel::refreshAll();
  const QSignalBlocker b(presets_);
  const int i = presets_->findText(QString::fromStdString(model_->scenario().name));
  if (i >= 0) presets_->setCurrentIndex(i);
  description_->setText(QString::fromStdString(model_->scenario().description));
}

void ScenarioPanel::updateVisibility() {
  const Scenario& s = model_->scenario();
  const bool open = s.controller == ControllerType::kOpenLoop;
  reference_->setVisible(!open);
  setpoint_->setVisible(!open && s.reference.type == ReferenceType::kSetpoint);
  circle_->setVisible(!open && s.reference.type == ReferenceType::kCircle);
  helix_->setVisible(!open && s.reference.type == ReferenceType::kHelix);
  open_loop_->setVisible(open);
}

// ---------------------------------------------------------------------------------------------

VehiclePanel::VehiclePanel(ScenarioModel* model, QWidget* parent) : EditorPanel(model, parent) {
  QGroupBox* g = addGroup(tr("Table 5.1"));
  addNumber(g, num("vehicle.arm_length", "Arm length l", "m", 0.05, 1));
  addNumber(g, num("vehicle.mass", "Mass m", "kg", 0.1, 10, true));
  addNumber(g, num("vehicle.Ixx", "Inertia Ixx", "kg m²", 1e-4, 0.1, true));
  addNumber(g, num("vehicle.Iyy", "Inertia Iyy", "kg m²", 1e-4, 0.1, true));
  addNumber(g, num("vehicle.Izz", "Inertia Izz", "kg m²", 1e-4, 0.1, true));
  addNumber(g, num("vehicle.Ir", "Rotor inertia Ir", "kg m²", 1e-8, 1e-4, true));
  addNumber(g, num("vehicle.thrust_coeff", "Thrust coeff. b", "N s²", 1e-6, 1e-3, true,
                   "f_i = b Ω_i² (the thesis's k ≡ b)"));
  addNumber(g, num("vehicle.drag_coeff", "Drag coeff. d", "N m s²", 1e-8, 1e-4, true));
  addNumber(g, num("vehicle.gravity", "Gravity g", "m/s²", 0, 20));
  QGroupBox* r = addGroup(tr("Rotor limits"));
  addNumber(r, num("vehicle.omega_min", "Ω min", "rad/s", 0, 300));
  addNumber(r, noneAllowed(num("vehicle.omega_max", "Ω max", "rad/s", 100, 2000, false,
                               "Upper rotor speed; \"none\" as in the thesis.")));
  addChoice(r, "vehicle.gyro_sign", tr("Gyroscopic sign"),
            {{tr("(2.20): ω_Γ = Ω1 − Ω2 + Ω3 − Ω4"), "eq_2_20"},
             {tr("(2.24) as printed"), "as_printed_2_24"}});
  QGroupBox* d = addGroup(tr("Derived"));
  hover_ = new QLabel(d);
  hover_->setObjectName(QStringLiteral("hoverSpeed"));
  static_cast<QFormLayout*>(d->layout())->addRow(tr("Hover speed Ω_H = √(mg/4b)"), hover_);
  static_cast<QVBoxLayout*>(body_->layout())->addStretch(1);
  refreshAll();
}

void VehiclePanel::refreshAll() {
  EditorPanel::refreshAll();
  hover_->setText(
      QStringLiteral("%1 rad/s").arg(model_->scenario().vehicle.hoverSpeed(), 0, 'f', 3));
}

// ---------------------------------------------------------------------------------------------

ControllerPanel::ControllerPanel(ScenarioModel* model, QWidget* parent)
    : EditorPanel(model, parent) {
  mpc_ = addGroup(tr("E-SSPC position control (§4.2.1)"));
  addNumber(mpc_, num("mpc.dt", "Sample time Δt", "s", 0.005, 0.5, true,
                      "A multiple of the attitude period."));
  addNumber(mpc_, integer("mpc.hp", "Prediction horizon hp", 1, 60, "Steps of Δt."));
  addNumber(mpc_, integer("mpc.hc", "Control horizon hc", 1, 60, "hc ≤ hp; later moves are held."));
  addChoice(mpc_, "mpc.reference_mode", tr("Reference vectors"),
            {{tr("zero (consistent)"), "zero"}, {tr("as printed (4.13)/(4.14)"), "as_printed"}});
  addNumber(mpc_, noneAllowed(num("mpc.tilt_limit", "Tilt limit", "rad", 0.05, 1.5707963, false,
                                  "Limit on φ_r, θ_r; \"none\" is the printed law.")));
  const char* zs[] = {"z", "ż"};
  const char* xys[] = {"x", "ẋ", "y", "ẏ"};
  for (int i = 0; i < 2; ++i)
    addNumber(mpc_, num("mpc.Q_z[" + std::to_string(i) + "]", (std::string("Q_z ") + zs[i]).c_str(),
                        "", 0.01, 1000, true, "Per prediction step."));
  addNumber(mpc_, num("mpc.R_z", "R_z (U1)", "", 0.001, 100, true, "Per move; > 0."));
  for (int i = 0; i < 2; ++i)
    addNumber(mpc_, num("mpc.G_z[" + std::to_string(i) + "]", (std::string("G_z ") + zs[i]).c_str(),
                        "", 0.01, 1000, true, "Terminal."));
  for (int i = 0; i < 4; ++i)
    addNumber(mpc_,
              num("mpc.Q_xy[" + std::to_string(i) + "]", (std::string("Q_xy ") + xys[i]).c_str(),
                  "", 0.01, 1000, true, "Per prediction step."));
  addNumber(mpc_, num("mpc.R_xy[0]", "R_xy u_x", "", 0.01, 100, true, "Per move; > 0."));
  addNumber(mpc_, num("mpc.R_xy[1]", "R_xy u_y", "", 0.01, 100, true, "Per move; > 0."));
  for (int i = 0; i < 4; ++i)
    addNumber(mpc_,
              num("mpc.G_xy[" + std::to_string(i) + "]", (std::string("G_xy ") + xys[i]).c_str(),
                  "", 0.01, 1000, true, "Terminal."));

  attitude_ = addGroup(tr("PD attitude loops (§4.2.2)"));
  addNumber(attitude_, num("attitude.period", "Period", "s", 0.0002, 0.01, true));
  for (const char* loop : {"roll", "pitch", "yaw"}) {
    const std::string p = std::string("attitude.") + loop;
    addNumber(attitude_,
              num(p + ".P", (std::string(loop) + " Kp").c_str(), "1/s²", 0.01, 100, true));
    addNumber(attitude_,
              num(p + ".D", (std::string(loop) + " Kd").c_str(), "1/s", 0.01, 100, true));
    addNumber(attitude_, num(p + ".N", (std::string(loop) + " N").c_str(), "1/s", 0.1, 1000, true));
  }

  pid_ = addGroup(tr("PID set point (§3, Table 5.2)"));
  auto* rows = new QComboBox(pid_);
  rows->setObjectName(QStringLiteral("tableRow"));
  rows->addItem(tr("Apply a Table 5.2 row…"));
  for (const auto& n : tableRowNames())
    rows->addItem(QString::fromStdString(n));
  static_cast<QFormLayout*>(pid_->layout())->addRow(tr("Table 5.2"), rows);
  connect(rows, &QComboBox::activated, this, [this, rows](int i) {
    if (i > 0)
      model_->edit("pid.table_row", nlohmann::json(rows->itemText(i).toStdString()).dump());
    rows->setCurrentIndex(0);
  });
  addNumber(pid_, num("pid.period", "Period", "s", 0.0002, 0.01, true));
  for (const char* loop : {"z", "roll", "pitch", "yaw"}) {
    const std::string p = std::string("pid.") + loop;
    addNumber(pid_, num(p + ".P", (std::string(loop) + " P").c_str(), "", 0.01, 100, true));
    addNumber(pid_, num(p + ".I", (std::string(loop) + " I").c_str(), "1/s", 0, 1));
    addNumber(pid_, num(p + ".D", (std::string(loop) + " D").c_str(), "s", 0.01, 100, true));
    addNumber(pid_, num(p + ".N", (std::string(loop) + " N").c_str(), "1/s", 0.1, 1000, true));
  }
  static_cast<QVBoxLayout*>(body_->layout())->addStretch(1);
  refreshAll();
}

void ControllerPanel::updateVisibility() {
  const ControllerType c = model_->scenario().controller;
  mpc_->setVisible(c == ControllerType::kMpc);
  attitude_->setVisible(c == ControllerType::kMpc);
  pid_->setVisible(c == ControllerType::kPid);
}

}  // namespace quadtrack::ui
