#include "scene_view.h"

#include <QEventLoop>
#include <QSaveFile>
#include <QTimer>
#include <QVBoxLayout>
#include <Qt3DCore/QAttribute>
#include <Qt3DCore/QBuffer>
#include <Qt3DCore/QEntity>
#include <Qt3DCore/QGeometry>
#include <Qt3DCore/QTransform>
#include <Qt3DExtras/QAbstractCameraController>
#include <Qt3DExtras/QCuboidMesh>
#include <Qt3DExtras/QCylinderMesh>
#include <Qt3DExtras/QForwardRenderer>
#include <Qt3DExtras/QPerVertexColorMaterial>
#include <Qt3DExtras/QPhongMaterial>
#include <Qt3DExtras/QSphereMesh>
#include <Qt3DExtras/Qt3DWindow>
#include <Qt3DRender/QCamera>
#include <Qt3DRender/QCameraLens>
#include <Qt3DRender/QDirectionalLight>
#include <Qt3DRender/QGeometryRenderer>
#include <Qt3DRender/QRenderCapture>
#include <QtMath>
#include <cmath>

#include "quadtrack/dynamics.h"
#include "quadtrack/run_history.h"

namespace quadtrack::ui {

namespace {
/// Orbit about the world z axis (z-up), tilt about the camera's right axis, pan, zoom.
class ZUpOrbitController : public Qt3DExtras::QAbstractCameraController {
 public:
  explicit ZUpOrbitController(Qt3DCore::QNode* parent) : QAbstractCameraController(parent) {}

 private:
  void moveCamera(const InputState& s, float dt) override {
    Qt3DRender::QCamera* cam = camera();
    if (!cam) return;
    if (s.leftMouseButtonActive) {
      cam->panAboutViewCenter(-s.rxAxisValue * lookSpeed() * dt, QVector3D(0, 0, 1));
      cam->tiltAboutViewCenter(-s.ryAxisValue * lookSpeed() * dt);
    } else if (s.rightMouseButtonActive || s.middleMouseButtonActive) {
      const float d = (cam->position() - cam->viewCenter()).length();
      cam->translate(QVector3D(-s.rxAxisValue, -s.ryAxisValue, 0) * 0.05f * d * linearSpeed() * dt);
    }
    if (s.tzAxisValue != 0) {
      const float d = (cam->position() - cam->viewCenter()).length();
      const float step = s.tzAxisValue * 0.2f * d * linearSpeed() * dt;
      if (d - step > 0.3f)
        cam->translate(QVector3D(0, 0, step), Qt3DRender::QCamera::DontTranslateViewCenter);
    }
  }
};

Qt3DExtras::QPhongMaterial* shaded(Qt3DCore::QEntity* parent, const QColor& c) {
  auto* m = new Qt3DExtras::QPhongMaterial(parent);
  m->setAmbient(c.darker(250));
  m->setDiffuse(c);
  m->setSpecular(QColor(60, 60, 60));
  return m;
}
QVector3D toQ(double x, double y, double z) {
  return QVector3D(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
}
}  // namespace

LineGeometry::LineGeometry(Qt3DCore::QEntity* parent, const QColor& color, bool strip)
    : color_(color) {
  entity_ = new Qt3DCore::QEntity(parent);
  auto* geometry = new Qt3DCore::QGeometry(entity_);
  buffer_ = new Qt3DCore::QBuffer(geometry);
  attribute_ = new Qt3DCore::QAttribute(geometry);
  attribute_->setName(Qt3DCore::QAttribute::defaultPositionAttributeName());
  attribute_->setVertexBaseType(Qt3DCore::QAttribute::Float);
  attribute_->setVertexSize(3);
  attribute_->setAttributeType(Qt3DCore::QAttribute::VertexAttribute);
  attribute_->setBuffer(buffer_);
  attribute_->setByteStride(3 * sizeof(float));
  geometry->addAttribute(attribute_);
  // Lines carry no normals, so they are drawn unlit with a per-vertex colour.
  color_buffer_ = new Qt3DCore::QBuffer(geometry);
  color_attribute_ = new Qt3DCore::QAttribute(geometry);
  color_attribute_->setName(Qt3DCore::QAttribute::defaultColorAttributeName());
  color_attribute_->setVertexBaseType(Qt3DCore::QAttribute::Float);
  color_attribute_->setVertexSize(3);
  color_attribute_->setAttributeType(Qt3DCore::QAttribute::VertexAttribute);
  color_attribute_->setBuffer(color_buffer_);
  color_attribute_->setByteStride(3 * sizeof(float));
  geometry->addAttribute(color_attribute_);
  renderer_ = new Qt3DRender::QGeometryRenderer(entity_);
  renderer_->setGeometry(geometry);
  renderer_->setPrimitiveType(strip ? Qt3DRender::QGeometryRenderer::LineStrip
                                    : Qt3DRender::QGeometryRenderer::Lines);
  entity_->addComponent(renderer_);
  entity_->addComponent(new Qt3DExtras::QPerVertexColorMaterial(entity_));
  setPoints({QVector3D(), QVector3D()});  // never empty (avoids a warning of the renderer)
}

void LineGeometry::setPoints(const std::vector<QVector3D>& pts) {
  QByteArray data(static_cast<qsizetype>(pts.size() * 3 * sizeof(float)), Qt::Uninitialized);
  auto* f = reinterpret_cast<float*>(data.data());
  for (const QVector3D& p : pts) {
    *f++ = p.x();
    *f++ = p.y();
    *f++ = p.z();
  }
  buffer_->setData(data);
  attribute_->setCount(static_cast<uint>(pts.size()));
  QByteArray colors(data.size(), Qt::Uninitialized);
  auto* c = reinterpret_cast<float*>(colors.data());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    *c++ = static_cast<float>(color_.redF());
    *c++ = static_cast<float>(color_.greenF());
    *c++ = static_cast<float>(color_.blueF());
  }
  color_buffer_->setData(colors);
  color_attribute_->setCount(static_cast<uint>(pts.size()));
  renderer_->setVertexCount(static_cast<int>(pts.size()));
}

int LineGeometry::vertexCount() const {
  return static_cast<int>(attribute_->count());
}

SceneView::SceneView(QWidget* parent) : QWidget(parent) {
  window_ = new Qt3DExtras::Qt3DWindow;
  window_->defaultFrameGraph()->setClearColor(QColor(0xf4, 0xf6, 0xf8));
  // Wrap the default frame graph in a render capture (for PNG export).
  capture_ = new Qt3DRender::QRenderCapture;
  window_->activeFrameGraph()->setParent(capture_);
  window_->setActiveFrameGraph(capture_);
  container_ = QWidget::createWindowContainer(window_, this);
  container_->setMinimumSize(200, 150);
  container_->setFocusPolicy(Qt::StrongFocus);
  auto* lay = new QVBoxLayout(this);
  lay->setContentsMargins(0, 0, 0, 0);
  lay->addWidget(container_);

  root_ = new Qt3DCore::QEntity;
  buildStatic();
  window_->setRootEntity(root_);

  Qt3DRender::QCamera* cam = window_->camera();
  cam->lens()->setPerspectiveProjection(45.0f, 16.0f / 9.0f, 0.05f, 2000.0f);
  cam->setUpVector(QVector3D(0, 0, 1));
  auto* ctrl = new ZUpOrbitController(root_);
  ctrl->setCamera(cam);
  ctrl->setLinearSpeed(20.0f);
  ctrl->setLookSpeed(180.0f);
  home_center_ = QVector3D(0, 0, 2);
  home_pos_ = QVector3D(5, -7, 5);
  resetView();
}

SceneView::~SceneView() = default;

void SceneView::buildStatic() {
  // Light from above and behind the default camera.
  auto* light_entity = new Qt3DCore::QEntity(root_);
  auto* light = new Qt3DRender::QDirectionalLight(light_entity);
  light->setWorldDirection(QVector3D(-0.3f, 0.5f, -1.0f));
  light->setIntensity(1.0f);
  light_entity->addComponent(light);

  // Ground grid, 1 m spacing.
  grid_ = std::make_unique<LineGeometry>(root_, QColor(0xc8, 0xcc, 0xd2), false);
  std::vector<QVector3D> g;
  for (int i = -10; i <= 10; ++i) {
    g.push_back(toQ(i, -10, 0));
    g.push_back(toQ(i, 10, 0));
    g.push_back(toQ(-10, i, 0));
    g.push_back(toQ(10, i, 0));
  }
  grid_->setPoints(g);
  const QColor axis_colors[3] = {QColor(220, 40, 40), QColor(40, 170, 40), QColor(40, 80, 220)};
  for (int a = 0; a < 3; ++a) {
    axes_[a] = std::make_unique<LineGeometry>(root_, axis_colors[a], false);
    QVector3D e;
    e[a] = 1.0f;
    axes_[a]->setPoints({QVector3D(), e});
  }
  // Dashed (every other segment), as in the plots, so the flown path shows where they coincide.
  reference_ = std::make_unique<LineGeometry>(root_, QColor(0x90, 0x90, 0x90), false);
  flown_line_ = std::make_unique<LineGeometry>(root_, QColor(0x10, 0x6e, 0xd8), true);

  // The vehicle: rotors 1/3 on the body x axis (1 at +x, the nose), 2/4 on y (4 at +y), as the
  // mixer (3.4) places them.
  auto* vehicle = new Qt3DCore::QEntity(root_);
  vehicle_tf_ = new Qt3DCore::QTransform(vehicle);
  vehicle->addComponent(vehicle_tf_);
  vehicle->setObjectName(QStringLiteral("vehicle"));
  const float l = 0.24f;
  for (int a = 0; a < 2; ++a) {
    auto* arm = new Qt3DCore::QEntity(vehicle);
    auto* mesh = new Qt3DExtras::QCuboidMesh(arm);
    mesh->setXExtent(a == 0 ? 2 * l : 0.03f);
    mesh->setYExtent(a == 0 ? 0.03f : 2 * l);
    mesh->setZExtent(0.02f);
    arm->addComponent(mesh);
    arm->addComponent(shaded(arm, QColor(0x50, 0x55, 0x5c)));
  }
  auto* hub = new Qt3DCore::QEntity(vehicle);
  auto* hub_mesh = new Qt3DExtras::QSphereMesh(hub);
  hub_mesh->setRadius(0.045f);
  hub->addComponent(hub_mesh);
  hub->addComponent(shaded(hub, QColor(0x30, 0x33, 0x38)));
  const QVector3D rotor_pos[4] = {{l, 0, 0.02f}, {0, -l, 0.02f}, {-l, 0, 0.02f}, {0, l, 0.02f}};
  for (int i = 0; i < 4; ++i) {
    auto* rotor = new Qt3DCore::QEntity(vehicle);
    auto* mesh = new Qt3DExtras::QCylinderMesh(rotor);
    mesh->setRadius(0.08f);
    mesh->setLength(0.012f);
    mesh->setSlices(24);
    auto* tf = new Qt3DCore::QTransform(rotor);
    tf->setTranslation(rotor_pos[i]);
    tf->setRotationX(90.0f);  // the cylinder's axis is y in Qt 3D; the rotor axis is z_B
    rotor->addComponent(mesh);
    rotor->addComponent(tf);
    rotor->addComponent(
        shaded(rotor, i == 0 ? QColor(0xe0, 0x30, 0x30) : QColor(0x70, 0x78, 0x84)));
  }
}

void SceneView::clear(const Scenario& sc) {
  flown_.clear();
  stride_ = 1;
  seen_ = 0;
  path_dirty_ = true;
  setReference(sc);
  const InitialState& is = sc.initial_state;
  setPose(makeState(is.position_m, is.velocity_mps, is.euler_rad, is.euler_rates_radps));
  resetView();
  redraw();
}

void SceneView::setReference(const Scenario& sc) {
  // Reference path, sampled analytically (none for open loop).
  std::vector<QVector3D> ref;
  QVector3D lo(-1, -1, 0), hi(1, 1, 1);
  if (sc.controller != ControllerType::kOpenLoop) {
    const int n = 2000;
    for (int i = 0; i <= n; ++i) {
      const ReferenceSample r = evaluateReference(sc.reference, sc.duration_s * i / n);
      if (sc.controller == ControllerType::kPid) {
        ref.push_back(
            toQ(sc.initial_state.position_m.x(), sc.initial_state.position_m.y(), r.pos_m.z()));
      } else {
        ref.push_back(toQ(r.pos_m.x(), r.pos_m.y(), r.pos_m.z()));
      }
    }
  }
  if (ref.size() < 2) ref = {QVector3D(), QVector3D()};
  if (ref.size() % 2) ref.pop_back();  // pairs of points: one dash each
  for (const QVector3D& p : ref) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], p[a]);
      hi[a] = std::max(hi[a], p[a]);
    }
  }
  reference_->setPoints(ref);
  const Eigen::Vector3d& p0 = sc.initial_state.position_m;
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::min(lo[a], static_cast<float>(p0[a]));
    hi[a] = std::max(hi[a], static_cast<float>(p0[a]));
  }
  const QVector3D center = (lo + hi) / 2;
  const float extent = std::max({hi.x() - lo.x(), hi.y() - lo.y(), hi.z() - lo.z(), 1.0f});
  home_center_ = center;
  home_pos_ = center + QVector3D(1.1f, -1.6f, 0.9f).normalized() * (1.6f * extent + 2.0f);
}

void SceneView::setPose(const State& s) {
  const Eigen::Matrix3d R = rotationWB(s[ix::phi], s[ix::theta], s[ix::psi]);
  QMatrix4x4 m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      m(r, c) = static_cast<float>(R(r, c));
  m(0, 3) = static_cast<float>(s[ix::x]);
  m(1, 3) = static_cast<float>(s[ix::y]);
  m(2, 3) = static_cast<float>(s[ix::z]);
  vehicle_tf_->setMatrix(m);
  last_vehicle_ = toQ(s[ix::x], s[ix::y], s[ix::z]);
}

void SceneView::append(const std::vector<Sample>& batch) {
  for (const Sample& smp : batch) {
    if (seen_++ % stride_ != 0) continue;
    if (flown_.size() >= kMaxPathPoints) {
      keepEveryOther(flown_);
      stride_ *= 2;
    }
    flown_.push_back(toQ(smp.s[ix::x], smp.s[ix::y], smp.s[ix::z]));
    path_dirty_ = true;
  }
  if (!batch.empty()) setPose(batch.back().s);
}

void SceneView::redraw() {
  if (path_dirty_) {
    if (flown_.size() >= 2) {
      flown_line_->setPoints(flown_);
    } else {
      const QVector3D p = flown_.empty() ? last_vehicle_ : flown_.front();
      flown_line_->setPoints({p, p});
    }
    path_dirty_ = false;
  }
  if (follow_) {
    Qt3DRender::QCamera* cam = window_->camera();
    const QVector3D offset = cam->position() - cam->viewCenter();
    cam->setViewCenter(last_vehicle_);
    cam->setPosition(last_vehicle_ + offset);
  }
}

void SceneView::setOverlays(const std::vector<std::pair<std::vector<QVector3D>, QColor>>& paths) {
  for (const auto& g : overlays_)
    delete g->entity();  // its components and geometry are its children
  overlays_.clear();
  for (const auto& [pts, color] : paths) {
    auto g = std::make_unique<LineGeometry>(root_, color, true);
    if (pts.size() >= 2) g->setPoints(pts);
    overlays_.push_back(std::move(g));
  }
}

void SceneView::setFollow(bool follow) {
  follow_ = follow;
  redraw();
}

void SceneView::resetView() {
  Qt3DRender::QCamera* cam = window_->camera();
  cam->setUpVector(QVector3D(0, 0, 1));
  cam->setViewCenter(home_center_);
  cam->setPosition(home_pos_);
  if (follow_) redraw();
}

int SceneView::flownPathPoints() const {
  return static_cast<int>(flown_.size());
}
int SceneView::referencePathPoints() const {
  return reference_->vertexCount();
}
QMatrix4x4 SceneView::vehicleTransform() const {
  return vehicle_tf_->matrix();
}

QString SceneView::exportPng(const QString& path) {
  Qt3DRender::QRenderCaptureReply* reply = capture_->requestCapture();
  QEventLoop loop;
  bool done = false;
  connect(reply, &Qt3DRender::QRenderCaptureReply::completed, &loop, [&] {
    done = true;
    loop.quit();
  });
  QTimer::singleShot(3000, &loop, &QEventLoop::quit);
  if (!reply->isComplete()) loop.exec();
  done = done || reply->isComplete();
  QString error;
  if (!done || reply->image().isNull()) {
    error =
        tr("the 3D view did not render a frame (is there a display? under the offscreen "
           "platform Qt 3D draws nothing)");
  } else {
    QSaveFile out(path);
    if (!out.open(QIODevice::WriteOnly)) {
      error = out.errorString();
    } else if (!reply->image().save(&out, "PNG")) {
      out.cancelWriting();
      error = tr("could not encode the PNG image");
    } else if (!out.commit()) {
      error = out.errorString();
    }
  }
  reply->deleteLater();
  return error;
}

}  // namespace quadtrack::ui
