#include "panels.h"

#include <QFileDialog>
#include <QFileInfo>
#include <QHBoxLayout>
#include <QPushButton>
#include <QScrollBar>
#include <QSignalBlocker>
#include <QToolButton>
#include <QVBoxLayout>
#include <cmath>
#include <nlohmann/json.hpp>

namespace quadtrack::ui {

EditorPanel::EditorPanel(ScenarioModel* model, QWidget* parent)
    : QScrollArea(parent), model_(model) {
  body_ = new QWidget(this);
  new QVBoxLayout(body_);
  setWidget(body_);
  setWidgetResizable(true);
  setHorizontalScrollBarPolicy(Qt::ScrollBarAlwaysOff);
}

QSize EditorPanel::minimumSizeHint() const {
  const int w =
      body_->minimumSizeHint().width() + verticalScrollBar()->sizeHint().width() + 2 * frameWidth();
  return {w, 160};
}

QSize EditorPanel::sizeHint() const {
  return {minimumSizeHint().width(), QScrollArea::sizeHint().height()};
}

QGroupBox* EditorPanel::addGroup(const QString& title) {
  auto* g = new QGroupBox(title, body_);
  auto* form = new QFormLayout(g);
  form->setFieldGrowthPolicy(QFormLayout::AllNonFixedFieldsGrow);
  static_cast<QVBoxLayout*>(body_->layout())->addWidget(g);
  return g;
}

NumberEditor* EditorPanel::addNumber(QGroupBox* group, const std::string& path,
                                     const QString& label_override) {
  NumberSpec spec = numberSpec(path);  // label, unit, slider and help from the registry
  const QString label = label_override.isEmpty() ? spec.label : label_override;
  auto* e = new NumberEditor(model_, std::move(spec), group);
  static_cast<QFormLayout*>(group->layout())->addRow(label, e);
  numbers_.push_back(e);
  return e;
}

void EditorPanel::addNumbers(QGroupBox* group, const std::string& path) {
  const ParamSpec* p = findParam(path);
  const int n = p ? p->size : 1;
  for (int i = 0; i < n; ++i)
    addNumber(group, p && p->size > 1 ? p->elementPath(i) : path);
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
  presets_->setPlaceholderText(tr("(not a preset)"));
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
             {tr("Nonlinear MPC, full model"), "nmpc"},
             {tr("PID set point (§3, §5.2)"), "pid"},
             {tr("Open loop (§5.1)"), "open_loop"}});
  addNumber(run, "duration");
  addNumber(run, "log_interval");

  reference_ = addGroup(tr("Reference"));
  addChoice(reference_, "reference.type", tr("Type"),
            {{tr("Set point"), "setpoint"},
             {tr("Circle (§5.3.2.1)"), "circle"},
             {tr("Helix (§5.3.2.2)"), "helix"},
             {tr("Figure-eight"), "figure8"},
             {tr("Waypoints"), "waypoints"},
             {tr("Imported (CSV)"), "csv"}});
  addChoice(reference_, "reference.heading", tr("Heading ψ_r"),
            {{tr("fixed (the yaw below)"), "fixed"},
             {tr("from the reference (its ψ)"), "from_reference"},
             {tr("direction of travel"), "velocity"}});
  setpoint_ = addGroup(tr("Set point"));
  addNumbers(setpoint_, "reference.setpoint.position");
  addNumbers(setpoint_, "reference.setpoint.euler");
  circle_ = addGroup(tr("Circle: x = r cos ωt, y = r sin ωt, z = z̄ − a cos ωt"));
  for (const char* f : {"radius", "period", "z_mean", "z_amplitude", "center", "yaw"})
    addNumbers(circle_, std::string("reference.circle.") + f);
  helix_ = addGroup(tr("Helix: x = r cos ωt, y = r sin ωt, z = z0 + c t"));
  for (const char* f : {"radius", "period", "z_start", "climb_rate", "center", "yaw"})
    addNumbers(helix_, std::string("reference.helix.") + f);

  figure8_ = addGroup(tr("Figure-eight: x = cx + a sin ωt, y = cy + b sin 2ωt, z = z0"));
  for (const char* f : {"amplitude_x", "amplitude_y", "period", "z", "center", "yaw"})
    addNumbers(figure8_, std::string("reference.figure8.") + f);
  waypoints_ = addGroup(tr("Waypoints"));
  addChoice(waypoints_, "reference.waypoints.interpolation", tr("Interpolation"),
            {{tr("min jerk (stop at each)"), "min_jerk"}, {tr("smooth (minimum snap)"), "smooth"}});
  addNumber(waypoints_, "reference.waypoints.yaw");
  waypoint_list_ = new QLabel(waypoints_);
  waypoint_list_->setObjectName(QStringLiteral("waypointList"));
  waypoint_list_->setWordWrap(true);
  waypoint_list_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  waypoint_list_->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Preferred);
  static_cast<QFormLayout*>(waypoints_->layout())->addRow(tr("Points"), waypoint_list_);

  csv_ = addGroup(tr("Imported trajectory (t, x, y, z[, ψ] rows, splined)"));
  csv_file_ = new QLabel(csv_);
  csv_file_->setObjectName(QStringLiteral("csvFile"));
  csv_file_->setWordWrap(true);
  csv_file_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  csv_file_->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Preferred);
  auto* choose = new QPushButton(tr("Choose…"), csv_);
  choose->setObjectName(QStringLiteral("chooseCsv"));
  choose->setToolTip(tr("Pick a CSV file of t, x, y, z[, psi] rows (or drop one on the window)"));
  connect(choose, &QPushButton::clicked, this, &ScenarioPanel::csvRequested);
  static_cast<QFormLayout*>(csv_->layout())->addRow(tr("File"), csv_file_);
  static_cast<QFormLayout*>(csv_->layout())->addRow(QString(), choose);
  addNumber(csv_, "reference.csv.yaw");

  open_loop_ = addGroup(tr("Open-loop rotor speeds"));
  addNumbers(open_loop_, "open_loop.omega");

  QGroupBox* init = addGroup(tr("Initial state"));
  for (const char* f : {"position", "velocity", "euler"})
    addNumbers(init, std::string("initial_state.") + f);
  static_cast<QVBoxLayout*>(body_->layout())->addStretch(1);
  refreshAll();
}

void ScenarioPanel::refreshAll() {
  EditorPanel::refreshAll();
  const QSignalBlocker b(presets_);
  // A scenario that is not a bundled preset (a file, a new name) shows no preset's name: the
  // combo goes blank with its placeholder instead of keeping the last preset chosen.
  presets_->setCurrentIndex(presets_->findText(QString::fromStdString(model_->scenario().name)));
  description_->setText(QString::fromStdString(model_->scenario().description));
  // The waypoints are a list in the scenario file (reference.waypoints.points): listed here.
  const auto& path = model_->scenario().reference.waypoints.path;
  QStringList rows;
  if (path) {
    for (const Waypoint& w : path->points()) {
      auto num = [](double v) { return QString::fromStdString(formatDisplay(v)); };
      QString row = tr("t %1 s: (%2, %3, %4) m")
                        .arg(num(w.t_s), num(w.pos_m.x()), num(w.pos_m.y()), num(w.pos_m.z()));
      if (!std::isnan(w.psi_rad)) row += tr(", ψ %1 rad").arg(num(w.psi_rad));
      rows << row;
    }
  }
  const CsvRef& csv = model_->scenario().reference.csv;
  csv_file_->setText(csv.path ? tr("%1: %2 rows, t %3 … %4 s%5")
                                    .arg(QString::fromStdString(csv.file))
                                    .arg(csv.path->rows())
                                    .arg(QString::fromStdString(formatDisplay(csv.path->tBegin())),
                                         QString::fromStdString(formatDisplay(csv.path->tEnd())),
                                         csv.path->hasHeading() ? tr(", with ψ") : QString())
                              : tr("none: choose a file or drop a .csv on the window"));
  waypoint_list_->setText(rows.isEmpty()
                              ? tr("none (a list of [t, x, y, z] rows in the scenario file: "
                                   "reference.waypoints.points)")
                              : rows.join(QStringLiteral("\n")));
}

void ScenarioPanel::updateVisibility() {
  const Scenario& s = model_->scenario();
  const bool open = s.controller == ControllerType::kOpenLoop;
  reference_->setVisible(!open);
  setpoint_->setVisible(!open && s.reference.type == ReferenceType::kSetpoint);
  circle_->setVisible(!open && s.reference.type == ReferenceType::kCircle);
  helix_->setVisible(!open && s.reference.type == ReferenceType::kHelix);
  figure8_->setVisible(!open && s.reference.type == ReferenceType::kFigure8);
  waypoints_->setVisible(!open && s.reference.type == ReferenceType::kWaypoints);
  // Also while "csv" waits for its file (refused without one): the group offers the file.
  const auto* pending_type = model_->pending("reference.type");
  csv_->setVisible(!open &&
                   (s.reference.type == ReferenceType::kCsv ||
                    (pending_type && pending_type->text.find("csv") != std::string::npos)));
  open_loop_->setVisible(open);
}

// ---------------------------------------------------------------------------------------------

VehiclePanel::VehiclePanel(ScenarioModel* model, QWidget* parent) : EditorPanel(model, parent) {
  QGroupBox* g = addGroup(tr("Table 5.1"));
  for (const char* f :
       {"arm_length", "mass", "Ixx", "Iyy", "Izz", "Ir", "thrust_coeff", "drag_coeff", "gravity"})
    addNumber(g, std::string("vehicle.") + f);
  QGroupBox* r = addGroup(tr("Rotor limits"));
  addNumber(r, "vehicle.omega_min");
  addNumber(r, "vehicle.omega_max");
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

DisturbancePanel::DisturbancePanel(ScenarioModel* model, QWidget* parent)
    : EditorPanel(model, parent) {
  QGroupBox* now = addGroup(tr("In force"));
  summary_ = new QLabel(now);
  summary_->setObjectName(QStringLiteral("disturbanceSummary"));
  summary_->setWordWrap(true);
  // Wrapped text follows the panel's width instead of widening it.
  summary_->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Preferred);
  static_cast<QFormLayout*>(now->layout())->addRow(summary_);
  QGroupBox* rotors = addGroup(tr("Rotors"));
  addNumber(rotors, "vehicle.motor_time_constant");
  addNumber(rotors, "vehicle.rotor_accel_limit");
  addNumbers(rotors, "initial_state.omega");
  QGroupBox* air = addGroup(tr("Drag and wind"));
  addNumbers(air, "vehicle.drag");
  addNumbers(air, "environment.wind.constant");
  gusts_ = new QLabel(air);
  gusts_->setObjectName(QStringLiteral("gustList"));
  gusts_->setWordWrap(true);
  gusts_->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Preferred);
  static_cast<QFormLayout*>(air->layout())->addRow(tr("Gusts"), gusts_);
  QGroupBox* turb = addGroup(tr("Dryden turbulence"));
  addChoice(turb, "environment.turbulence.model", tr("Turbulence"),
            {{tr("none"), "none"}, {tr("Dryden"), "dryden"}});
  for (const char* f : {"wind_speed_20ft", "altitude", "airspeed", "sample_time", "seed"})
    addNumber(turb, std::string("environment.turbulence.") + f);
  QGroupBox* sensors = addGroup(tr("Sensors"));
  for (const char* f : {"position", "velocity", "angles", "rates"})
    addNumber(sensors, std::string("sensors.noise.") + f);
  addNumber(sensors, "sensors.delay");
  addNumber(sensors, "sensors.seed");
  QGroupBox* plant = addGroup(tr("Plant (model mismatch)"));
  auto* note = new QLabel(tr("The simulated vehicle; \"auto\" = the controllers' vehicle."), plant);
  note->setWordWrap(true);
  note->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Preferred);
  static_cast<QFormLayout*>(plant->layout())->addRow(note);
  const QString prefix = QStringLiteral("Plant: ");
  auto plantField = [&](const std::string& path) {
    const QString l = numberSpec(path).label;
    addNumber(plant, path, l.startsWith(prefix) ? l.mid(prefix.size()) : l);
  };
  for (const char* f : {"mass", "Ixx", "Iyy", "Izz", "Ir", "thrust_coeff", "drag_coeff",
                        "arm_length", "motor_time_constant"})
    plantField(std::string("plant.") + f);
  for (int i = 0; i < 3; ++i)
    plantField("plant.drag[" + std::to_string(i) + "]");
  static_cast<QVBoxLayout*>(body_->layout())->addStretch(1);
  refreshAll();
}

void DisturbancePanel::refreshAll() {
  EditorPanel::refreshAll();
  const Scenario& sc = model_->scenario();
  QStringList on;
  if (sc.vehicle.hasMotorDynamics())
    on << tr("rotor lag τ = %1 s").arg(sc.vehicle.motor_time_constant_s);
  if (sc.vehicle.hasDrag()) on << tr("drag");
  if (sc.environment.wind_constant_mps != Eigen::Vector3d::Zero())
    on << tr("wind %1 m/s").arg(sc.environment.wind_constant_mps.norm(), 0, 'g', 3);
  if (!sc.environment.gusts.empty()) on << tr("%n gust(s)", "", int(sc.environment.gusts.size()));
  if (sc.environment.turbulence.model == TurbulenceModel::kDryden) on << tr("Dryden turbulence");
  if (sc.sensors.hasNoise()) on << tr("sensor noise");
  if (sc.sensors.delay_s > 0) on << tr("delay %1 s").arg(sc.sensors.delay_s);
  if (sc.hasPlantMismatch()) {
    const VehicleParams pv = sc.plantVehicle();
    QString m = tr("plant ≠ model");
    if (pv.mass_kg != sc.vehicle.mass_kg)
      m +=
          tr(" (mass %1 kg, the controllers assume %2 kg)").arg(pv.mass_kg).arg(sc.vehicle.mass_kg);
    on << m;
  }
  summary_->setText(on.isEmpty() ? tr("The thesis's ideal world: instantaneous rotors, no air, "
                                      "perfect measurements, the controllers know the plant.")
                                 : on.join(QStringLiteral(" · ")));
  QStringList g;
  for (const WindGust& gust : sc.environment.gusts)
    g << tr("%1 s for %2 s, peak (%3, %4, %5) m/s")
             .arg(gust.start_s)
             .arg(gust.duration_s)
             .arg(gust.amplitude_mps.x())
             .arg(gust.amplitude_mps.y())
             .arg(gust.amplitude_mps.z());
  gusts_->setText(g.isEmpty() ? tr("none (a list in the scenario file: environment.gusts)")
                              : g.join(QStringLiteral("\n")));
}

// ---------------------------------------------------------------------------------------------

ControllerPanel::ControllerPanel(ScenarioModel* model, QWidget* parent)
    : EditorPanel(model, parent) {
  mpc_ = addGroup(tr("E-SSPC position control (§4.2.1)"));
  addNumber(mpc_, "mpc.dt");
  addNumber(mpc_, "mpc.hp");
  addNumber(mpc_, "mpc.hc");
  addChoice(mpc_, "mpc.reference_mode", tr("Reference vectors"),
            {{tr("zero (consistent)"), "zero"}, {tr("as printed (4.13)/(4.14)"), "as_printed"}});
  addNumber(mpc_, "mpc.tilt_limit");
  for (const char* w : {"Q_z", "R_z", "G_z", "Q_xy", "R_xy", "G_xy"})
    addNumbers(mpc_, std::string("mpc.") + w);
  addChoice(mpc_, "mpc.disturbance_model", tr("Disturbance model"),
            {{tr("none (the thesis)"), "none"}, {tr("input step (offset-free)"), "input_step"}});
  addNumber(mpc_, "mpc.observer_pole");
  addChoice(mpc_, "mpc.constraints.enabled", tr("Constraints"),
            {{tr("off: closed form + tilt clip"), "false"}, {tr("on: QP (§13.6)"), "true"}});
  addNumber(mpc_, "mpc.constraints.tilt");
  addChoice(mpc_, "mpc.constraints.thrust", tr("Thrust bound"),
            {{tr("rotor limits"), "rotor_limits"}, {tr("none"), "none"}});
  addNumbers(mpc_, "mpc.constraints.move_rate");
  addNumber(mpc_, "mpc.constraints.z_min");
  addChoice(mpc_, "mpc.learned_feedforward", tr("Learned FF"),
            {{tr("off"), "false"}, {tr("on (§18.3)"), "true"}});
  addLearnedModelRow(mpc_);

  nmpc_ = addGroup(tr("Nonlinear MPC on the full model"));
  addNumber(nmpc_, "nmpc.dt");
  addNumber(nmpc_, "nmpc.horizon");
  addNumber(nmpc_, "nmpc.rk4_steps");
  for (const char* w : {"Q_position", "Q_velocity", "Q_attitude", "Q_rates"})
    addNumbers(nmpc_, std::string("nmpc.") + w);
  addNumber(nmpc_, "nmpc.R_input");
  addNumber(nmpc_, "nmpc.terminal_factor");
  addChoice(nmpc_, "nmpc.disturbance_model", tr("Disturbance model"),
            {{tr("none"), "none"}, {tr("acceleration step (offset-free)"), "input_step"}});
  addNumber(nmpc_, "nmpc.observer_pole");
  addNumber(nmpc_, "nmpc.max_iterations");
  addNumber(nmpc_, "nmpc.tolerance");
  addChoice(
      nmpc_, "nmpc.constraints.enabled", tr("State constraints"),
      {{tr("off: rotor limits only"), "false"}, {tr("on: tilt, floor, thrust rate"), "true"}});
  addNumber(nmpc_, "nmpc.constraints.tilt");
  addNumber(nmpc_, "nmpc.constraints.move_rate");
  addNumber(nmpc_, "nmpc.constraints.z_min");
  addLearnedModelRow(nmpc_);

  attitude_ = addGroup(tr("PD attitude loops (§4.2.2)"));
  addNumber(attitude_, "attitude.period");
  for (const char* loop : {"roll", "pitch", "yaw"})
    for (const char* g : {"P", "D", "N"})
      addNumber(attitude_, std::string("attitude.") + loop + "." + g);

  pid_ = addGroup(tr("PID set point (§3, Table 5.2)"));
  auto* rows = new QComboBox(pid_);
  rows->setObjectName(QStringLiteral("tableRow"));
  rows->addItem(tr("Apply a Table 5.2 row…"));
  for (const auto& n : tableRowNames())
    rows->addItem(QString::fromStdString(n));
  static_cast<QFormLayout*>(pid_->layout())->addRow(tr("Table 5.2"), rows);
  connect(rows, &QComboBox::activated, this, [this, rows](int i) {
    if (i > 0) model_->edit("pid.table_row", rows->itemText(i).toStdString());
    rows->setCurrentIndex(0);
  });
  addNumber(pid_, "pid.period");
  for (const char* loop : {"z", "roll", "pitch", "yaw"})
    for (const char* g : {"P", "I", "D", "N"})
      addNumber(pid_, std::string("pid.") + loop + "." + g);
  static_cast<QVBoxLayout*>(body_->layout())->addStretch(1);
  refreshAll();
}

void ControllerPanel::addLearnedModelRow(QGroupBox* group) {
  // The learned model correction (docs/model.md §18): a file of Tools -> Learn model.
  auto* label = new QLabel(group);
  label->setObjectName(QStringLiteral("learnedModel"));
  label->setWordWrap(true);
  label->setTextInteractionFlags(Qt::TextSelectableByMouse);
  label->setSizePolicy(QSizePolicy::Ignored, QSizePolicy::Preferred);
  learned_.push_back(label);
  auto* lrow = new QHBoxLayout;
  // Tool buttons: the dock's width is its widest row, and these must not set it.
  auto* lchoose = new QToolButton(group);
  lchoose->setText(tr("Choose…"));
  lchoose->setObjectName(QStringLiteral("chooseLearnedModel"));
  lchoose->setToolTip(tr("A model file of Tools → Learn model or quadtrack --learn"));
  auto* lnone = new QToolButton(group);
  lnone->setText(tr("None"));
  lnone->setObjectName(QStringLiteral("clearLearnedModel"));
  auto* llearn = new QToolButton(group);
  llearn->setText(tr("Learn…"));
  llearn->setObjectName(QStringLiteral("learnModel"));
  lrow->addWidget(lchoose);
  lrow->addWidget(lnone);
  lrow->addWidget(llearn);
  lrow->addStretch(1);
  static_cast<QFormLayout*>(group->layout())->addRow(tr("Learned model"), label);
  static_cast<QFormLayout*>(group->layout())->addRow(QString(), lrow);
  connect(lchoose, &QToolButton::clicked, this, [this, label] {
    const QString f = QFileDialog::getOpenFileName(this, tr("Learned model"), QString(),
                                                   tr("Learned model (*.json)"));
    if (f.isEmpty()) return;
    const Issues issues =
        model_->editMany({{"nmpc.learned_model",
                           nlohmann::json(QFileInfo(f).absoluteFilePath().toStdString()).dump()}},
                         tr("Learned model %1").arg(QFileInfo(f).fileName()));
    if (!issues.empty())
      label->setText(tr("Not used: %1").arg(QString::fromStdString(issues.front().message())));
  });
  connect(lnone, &QToolButton::clicked, this, [this] {
    std::vector<Assignment> changes = {{"nmpc.learned_model", "\"\""}};
    if (model_->scenario().mpc.learned_feedforward)
      changes.insert(changes.begin(), {"mpc.learned_feedforward", "false"});
    model_->editMany(changes, tr("No learned model"));
  });
  connect(llearn, &QToolButton::clicked, this, &ControllerPanel::learnRequested);
}

QString ControllerPanel::learnedModelText() const {
  const NmpcSettings& n = model_->scenario().nmpc;
  if (!n.learned) return tr("none: the nominal model (2.24)");
  const LearnedModelInfo& i = n.learned->info;
  return tr("%1 (from %2): residual %3 → %4 m/s²")
      .arg(QFileInfo(QString::fromStdString(n.learned_model)).fileName(),
           QString::fromStdString(i.scenario),
           QString::fromStdString(formatDisplay(i.nominal_validation_rms, 3)),
           QString::fromStdString(formatDisplay(i.validation_rms, 3)));
}

void ControllerPanel::updateVisibility() {
  const ControllerType c = model_->scenario().controller;
  mpc_->setVisible(c == ControllerType::kMpc);
  nmpc_->setVisible(c == ControllerType::kNmpc);
  for (QLabel* learned : learned_) {
    learned->setText(learnedModelText());
    const NmpcSettings& n = model_->scenario().nmpc;
    learned->setToolTip(n.learned ? tr("%1\n%2 weights (linear path and network), digest %3")
                                        .arg(QString::fromStdString(n.learned_model))
                                        .arg(n.learned->net.parameterCount() + 3 * kLearnedInputs)
                                        .arg(QString::fromStdString(n.learned->digest))
                                  : QString());
  }
  attitude_->setVisible(c == ControllerType::kMpc);
  pid_->setVisible(c == ControllerType::kPid);
}

}  // namespace quadtrack::ui
