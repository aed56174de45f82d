#include "scene_view.h"

#include <QVector4D>

#include <functional>

#include <QLabel>

#include <QEventLoop>
#include <QSaveFile>
#include <QSurfaceFormat>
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
#include <Qt3DExtras/QPhongMaterial>
#include <Qt3DExtras/QSphereMesh>
#include <Qt3DExtras/Qt3DWindow>
#include <Qt3DRender/QCamera>
#include <Qt3DRender/QCameraLens>
#include <Qt3DRender/QDepthTest>
#include <Qt3DRender/QDirectionalLight>
#include <Qt3DRender/QEffect>
#include <Qt3DRender/QFilterKey>
#include <Qt3DRender/QGeometryRenderer>
#include <Qt3DRender/QGraphicsApiFilter>
#include <Qt3DRender/QMaterial>
#include <Qt3DRender/QNoDepthMask>
#include <Qt3DRender/QRenderCapabilities>
#include <Qt3DRender/QRenderCapture>
#include <Qt3DRender/QRenderPass>
#include <Qt3DRender/QRenderSettings>
#include <Qt3DRender/QShaderProgram>
#include <Qt3DRender/QTechnique>
#include <QtMath>
#include <algorithm>
#include <cmath>
#include <utility>

#include "quadtrack/dynamics.h"
#include "quadtrack/run_history.h"
#include "quadtrack/signals.h"

namespace quadtrack::ui {

namespace {
/// Orbit about the world z axis (z-up), tilt about the camera's right axis, pan, zoom.
class ZUpOrbitController : public Qt3DExtras::QAbstractCameraController {
 public:
  explicit ZUpOrbitController(Qt3DCore::QNode* parent) : QAbstractCameraController(parent) {}
  /// Called when the user moves the camera (a drag or the wheel).
  std::function<void()> onUserMove;

 private:
  void moveCamera(const InputState& s, float dt) override {
    Qt3DRender::QCamera* cam = camera();
    if (!cam) return;
    const bool dragging =
        s.leftMouseButtonActive || s.rightMouseButtonActive || s.middleMouseButtonActive;
    const bool input =
        (dragging && (s.rxAxisValue != 0 || s.ryAxisValue != 0)) || s.tzAxisValue != 0;
    if (input && onUserMove) onUserMove();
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

namespace {
/// An unlit material for lines: a fragment is its vertex's colour as given. Qt 3D's
/// QPerVertexColorMaterial lights its colour instead (Phong, the colour both ambient and
/// diffuse): lines have no normals, so it drew the square of each channel (#106ed8 as #012fb7
/// under llvmpipe, the viridis colouring bent with it), and normalising a zero normal is
/// undefined on a GPU. One technique for OpenGL 3.2 core and later (Qt3DWindow asks for 4.3
/// core), one for OpenGL 2 and ES 2; both in the forward renderer's "forward" style.
Qt3DRender::QMaterial* makeLineMaterial(Qt3DCore::QNode* parent) {
  struct Variant {
    Qt3DRender::QGraphicsApiFilter::Api api;
    Qt3DRender::QGraphicsApiFilter::OpenGLProfile profile;
    int major, minor;
    const char *vertex, *fragment;
  };
  static constexpr const char* kCoreVertex =
      "#version 150 core\n"
      "in vec3 vertexPosition;\nin vec3 vertexColor;\nout vec3 color;\nuniform mat4 mvp;\n"
      "void main() { color = vertexColor; gl_Position = mvp * vec4(vertexPosition, 1.0); }\n";
  static constexpr const char* kCoreFragment =
      "#version 150 core\n"
      "in vec3 color;\nout vec4 fragColor;\nvoid main() { fragColor = vec4(color, 1.0); }\n";
  static constexpr const char* kEs2Vertex =
      "attribute vec3 vertexPosition;\nattribute vec3 vertexColor;\nvarying vec3 color;\n"
      "uniform mat4 mvp;\n"
      "void main() { color = vertexColor; gl_Position = mvp * vec4(vertexPosition, 1.0); }\n";
  static constexpr const char* kEs2Fragment =
      "#ifdef GL_ES\nprecision mediump float;\n#endif\n"
      "varying vec3 color;\nvoid main() { gl_FragColor = vec4(color, 1.0); }\n";
  using Filter = Qt3DRender::QGraphicsApiFilter;
  const Variant variants[] = {
      {Filter::OpenGL, Filter::CoreProfile, 3, 2, kCoreVertex, kCoreFragment},
      {Filter::OpenGL, Filter::NoProfile, 2, 0, kEs2Vertex, kEs2Fragment},
      {Filter::OpenGLES, Filter::NoProfile, 2, 0, kEs2Vertex, kEs2Fragment}};
  auto* material = new Qt3DRender::QMaterial(parent);
  auto* effect = new Qt3DRender::QEffect(material);
  for (const Variant& v : variants) {
    auto* technique = new Qt3DRender::QTechnique(effect);
    technique->graphicsApiFilter()->setApi(v.api);
    technique->graphicsApiFilter()->setProfile(v.profile);
    technique->graphicsApiFilter()->setMajorVersion(v.major);
    technique->graphicsApiFilter()->setMinorVersion(v.minor);
    auto* style = new Qt3DRender::QFilterKey(technique);
    style->setName(QStringLiteral("renderingStyle"));
    style->setValue(QStringLiteral("forward"));
    technique->addFilterKey(style);
    auto* pass = new Qt3DRender::QRenderPass(technique);
    auto* program = new Qt3DRender::QShaderProgram(pass);
    program->setVertexShaderCode(QByteArray(v.vertex));
    program->setFragmentShaderCode(QByteArray(v.fragment));
    pass->setShaderProgram(program);
    technique->addRenderPass(pass);
    effect->addTechnique(technique);
  }
  material->setEffect(effect);
  return material;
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
  material_ = makeLineMaterial(entity_);
  entity_->addComponent(material_);
  setPoints({QVector3D(), QVector3D()});  // never empty (avoids a warning of the renderer)
}

namespace {
/// True when `pts` continues the line `uploaded` (drawn in one colour when `uniform`): its first
/// uploaded.size() points are that line (the caller knows; the last of them is checked), and
/// `new_rgb` colours its new points when the line has a colour per point (empty when it is in
/// one colour). The test of LineGeometry::extend and SegmentedLine::extend.
bool continuesLine(const std::vector<QVector3D>& uploaded, bool uniform,
                   const std::vector<QVector3D>& pts, const std::vector<QVector3D>& new_rgb) {
  const std::size_t old = uploaded.size(), n = pts.size();
  if (old == 0 || n < old || pts[old - 1] != uploaded.back()) return false;
  return new_rgb.empty() ? uniform || n == old : !uniform && new_rgb.size() == n - old;
}

/// Sizes `v`, about to be overwritten, for `want` elements; memory sized by a much longer line
/// before is given back first (as SampleStore::prepare does).
template <class T>
void sizeFor(std::vector<T>& v, std::size_t want) {
  if (v.capacity() > 2 * want + 16384) std::vector<T>().swap(v);
  v.reserve(want);
}

/// The vertices' floats, three per vertex, into `room` vertices' bytes (zeros beyond them).
QByteArray floatsOf(const QVector3D* v, std::size_t n, std::size_t room) {
  QByteArray data(static_cast<qsizetype>(room * 3 * sizeof(float)), '\0');
  auto* f = reinterpret_cast<float*>(data.data());
  for (std::size_t i = 0; i < n; ++i) {
    *f++ = v[i].x();
    *f++ = v[i].y();
    *f++ = v[i].z();
  }
  return data;
}
QVector3D rgbOf(const QColor& c) {
  return QVector3D(static_cast<float>(c.redF()), static_cast<float>(c.greenF()),
                   static_cast<float>(c.blueF()));
}
}  // namespace

void LineGeometry::upload(std::size_t room) {
  room_ = std::max({room, reserved_, pts_.size()});
  buffer_->setData(floatsOf(pts_.data(), pts_.size(), room_));
  color_buffer_->setData(floatsOf(rgb_.data(), rgb_.size(), room_));
  attribute_->setCount(static_cast<uint>(pts_.size()));
  color_attribute_->setCount(static_cast<uint>(pts_.size()));
  renderer_->setVertexCount(static_cast<int>(pts_.size()));
}

void LineGeometry::setPoints(const std::vector<QVector3D>& pts) {
  setPoints(pts.data(), pts.size(), nullptr);
}

void LineGeometry::setPoints(const std::vector<QVector3D>& pts, const std::vector<QVector3D>& rgb) {
  setPoints(pts.data(), pts.size(), rgb.size() == pts.size() ? rgb.data() : nullptr);
}

void LineGeometry::setPoints(const QVector3D* pts, std::size_t n, const QVector3D* rgb) {
  // The same line again in one colour (the reference after a what-if of a gain): nothing to
  // upload.
  if (!rgb && uniform_ && n > 0 && n == pts_.size() && std::equal(pts, pts + n, pts_.begin()))
    return;
  sizeFor(pts_, std::max(n, reserved_));
  pts_.assign(pts, pts + n);
  sizeFor(rgb_, std::max(n, reserved_));
  if (rgb)
    rgb_.assign(rgb, rgb + n);
  else
    rgb_.assign(n, rgbOf(color_));
  uniform_ = rgb == nullptr;
  upload(n);
}

bool LineGeometry::extend(const std::vector<QVector3D>& pts,
                          const std::vector<QVector3D>& new_rgb) {
  const std::size_t old = pts_.size(), n = pts.size();
  const bool per_point = !new_rgb.empty();
  if (!continuesLine(pts_, uniform_, pts, new_rgb)) return false;
  appendPoints(pts.data() + old, n - old, per_point ? new_rgb.data() : nullptr);
  return true;
}

void LineGeometry::appendPoints(const QVector3D* pts, std::size_t count, const QVector3D* rgb) {
  if (count == 0) return;
  const std::size_t old = pts_.size(), n = old + count;
  pts_.insert(pts_.end(), pts, pts + count);
  if (rgb)
    rgb_.insert(rgb_.end(), rgb, rgb + count);
  else
    rgb_.resize(n, rgbOf(color_));
  if (n > room_) {
    upload(2 * n);  // room for as many again: a whole upload per doubling (beyond reserve())
    return;
  }
  const qsizetype at = static_cast<qsizetype>(old * 3 * sizeof(float));
  buffer_->updateData(at, floatsOf(pts_.data() + old, count, count));
  color_buffer_->updateData(at, floatsOf(rgb_.data() + old, count, count));
  attribute_->setCount(static_cast<uint>(n));
  color_attribute_->setCount(static_cast<uint>(n));
  renderer_->setVertexCount(static_cast<int>(n));
}

SegmentedLine::SegmentedLine(Qt3DCore::QEntity* parent, const QColor& color, std::size_t max_points)
    : parent_(parent), color_(color) {
  for (std::size_t i = 0; i < segmentsFor(max_points); ++i)
    segmentAt(i).entity()->setEnabled(false);
  setPoints({QVector3D(), QVector3D()});
}

std::size_t SegmentedLine::segmentsFor(std::size_t points) {
  constexpr std::size_t k = kSegmentPoints;
  return points <= k ? 1 : 1 + (points - k + (k - 2)) / (k - 1);
}

LineGeometry& SegmentedLine::segmentAt(std::size_t i) {
  while (segments_.size() <= i) {
    // Beyond those created up front, a segment is drawn after the lines created since.
    segments_.push_back(std::make_unique<LineGeometry>(parent_, color_, true));
    segments_.back()->reserve(kSegmentPoints);
  }
  return *segments_[i];
}

void SegmentedLine::use(std::size_t segments) {
  for (std::size_t i = 0; i < std::max(segments, used_); ++i)
    segmentAt(i).entity()->setEnabled(i < segments);
  used_ = segments;
}

void SegmentedLine::uploadFrom(std::size_t first) {
  // Each segment from `first` on, whole, from the line's own copies.
  const std::size_t n = pts_.size(), segments = segmentsFor(n);
  for (std::size_t i = first; i < segments; ++i) {
    const auto begin = static_cast<long>(i * (kSegmentPoints - 1));
    const auto end = static_cast<long>(std::min(n, i * (kSegmentPoints - 1) + kSegmentPoints));
    // Straight from the line's copies (no vector of the segment's points in between).
    segmentAt(i).setPoints(pts_.data() + begin, static_cast<std::size_t>(end - begin),
                           uniform_ ? nullptr : rgb_.data() + begin);
  }
  use(segments);
}

void SegmentedLine::setPoints(const std::vector<QVector3D>& pts) {
  pts_.assign(pts.begin(), pts.end());
  rgb_.assign(pts.size(), rgbOf(color_));
  uniform_ = true;
  uploadFrom(0);
}

void SegmentedLine::setPoints(const std::vector<QVector3D>& pts,
                              const std::vector<QVector3D>& rgb) {
  if (rgb.size() != pts.size()) {
    setPoints(pts);
    return;
  }
  pts_.assign(pts.begin(), pts.end());
  rgb_.assign(rgb.begin(), rgb.end());
  uniform_ = false;
  uploadFrom(0);
}

bool SegmentedLine::extend(const std::vector<QVector3D>& pts,
                           const std::vector<QVector3D>& new_rgb) {
  const std::size_t old = pts_.size(), n = pts.size();
  const bool per_point = !new_rgb.empty();
  if (!continuesLine(pts_, uniform_, pts, new_rgb)) return false;
  if (n == old) return true;
  pts_.insert(pts_.end(), pts.begin() + static_cast<long>(old), pts.end());
  if (per_point)
    rgb_.insert(rgb_.end(), new_rgb.begin(), new_rgb.end());
  else
    rgb_.resize(n, rgbOf(color_));
  // The last segment in use takes what it has room for; the ones after it are new, whole.
  const std::size_t last = used_ - 1;
  const std::size_t last_end = std::min(n, last * (kSegmentPoints - 1) + kSegmentPoints);
  if (last_end > old)
    segmentAt(last).appendPoints(pts_.data() + old, last_end - old,
                                 per_point ? rgb_.data() + old : nullptr);
  if (segmentsFor(n) > used_) uploadFrom(used_);
  return true;
}

void SegmentedLine::reserve(std::size_t points) {
  pts_.reserve(points);
  rgb_.reserve(points);
}

void SegmentedLine::setColor(const QColor& color) {
  color_ = color;
  uniform_ = true;
  rgb_.assign(pts_.size(), rgbOf(color_));
  for (auto& s : segments_)
    s->setColor(color);
}

int SegmentedLine::vertexCount() const {
  int n = 0;
  for (std::size_t i = 0; i < used_; ++i)
    n += segments_[i]->vertexCount() - (i > 0 ? 1 : 0);
  return n;
}

namespace {
/// The segments' vertices or colours end to end, each joint once.
template <class F>
std::vector<QVector3D> joined(const std::vector<std::unique_ptr<LineGeometry>>& segments,
                              std::size_t used, F of) {
  std::vector<QVector3D> all;
  for (std::size_t i = 0; i < used; ++i) {
    const std::vector<QVector3D> v = of(*segments[i]);
    all.insert(all.end(), v.begin() + (i > 0 ? 1 : 0), v.end());
  }
  return all;
}
}  // namespace

std::vector<QVector3D> SegmentedLine::bufferPoints() const {
  return joined(segments_, used_, [](const LineGeometry& g) { return g.bufferPoints(); });
}

std::vector<QVector3D> SegmentedLine::bufferColours() const {
  return joined(segments_, used_, [](const LineGeometry& g) { return g.bufferColours(); });
}

void LineGeometry::drawOnTop() {
  // Every pass of the material's effect: depth test always passes, depth is not written.
  for (Qt3DRender::QTechnique* t : material_->effect()->techniques())
    for (Qt3DRender::QRenderPass* pass : t->renderPasses()) {
      auto* depth = new Qt3DRender::QDepthTest(pass);
      depth->setDepthFunction(Qt3DRender::QDepthTest::Always);
      pass->addRenderState(depth);
      pass->addRenderState(new Qt3DRender::QNoDepthMask(pass));
    }
  on_top_ = true;
}

void LineGeometry::drawBeneath() {
  for (Qt3DRender::QTechnique* t : material_->effect()->techniques())
    for (Qt3DRender::QRenderPass* pass : t->renderPasses())
      pass->addRenderState(new Qt3DRender::QNoDepthMask(pass));
}

void LineGeometry::reserve(std::size_t points) {
  reserved_ = points;
  pts_.reserve(points);
  rgb_.reserve(points);
}

void LineGeometry::setColor(const QColor& color) {
  color_ = color;
  uniform_ = true;
  rgb_.assign(pts_.size(), rgbOf(color_));
  color_buffer_->setData(floatsOf(rgb_.data(), rgb_.size(), room_));
}

namespace {
std::vector<QVector3D> verticesOf(const QByteArray& data, int n) {
  std::vector<QVector3D> v(static_cast<std::size_t>(n));
  const auto* f = reinterpret_cast<const float*>(data.constData());
  for (QVector3D& p : v) {
    p = QVector3D(f[0], f[1], f[2]);
    f += 3;
  }
  return v;
}
}  // namespace

std::vector<QVector3D> LineGeometry::bufferPoints() const {
  return verticesOf(buffer_->data(), vertexCount());
}
std::vector<QVector3D> LineGeometry::bufferColours() const {
  return verticesOf(color_buffer_->data(), vertexCount());
}

int LineGeometry::vertexCount() const {
  return static_cast<int>(attribute_->count());
}

SceneView::SceneView(QWidget* parent, Antialiasing aa) : QWidget(parent) {
  window_ = new Qt3DExtras::Qt3DWindow;
  window_->defaultFrameGraph()->setClearColor(QColor(0xf4, 0xf6, 0xf8));
  // A frame only when something in the scene changed (a path upload, the vehicle's pose, the
  // camera, a capture), not at every vertical blank as Qt 3D's default does: with software GL
  // the idle window burnt ~0.8 of a core (3.3 s of CPU in 4 s under Xvfb + llvmpipe), which the
  // simulation worker and the what-if then did not have.
  window_->renderSettings()->setRenderPolicy(Qt3DRender::QRenderSettings::OnDemand);
  // Qt 3D probes its GL context when it is made (invalid offscreen, where nothing is drawn).
  if (const Qt3DRender::QRenderCapabilities* caps = window_->renderSettings()->renderCapabilities();
      caps && caps->isValid())
    renderer_ = caps->renderer();
  const bool software = isSoftwareRenderer(renderer_);
  if (software) path_budget_ = kSoftwarePathPoints;
  budget_ = path_budget_;
  // Multisampling as chosen (Antialiasing). Qt3DWindow asks for 4 samples and makes that the
  // application's default format, from which Qt 3D's renderer makes its GL context: both are
  // set, before the window exists. A software rasterizer spends most of a frame on the samples.
  multisamples_ =
      aa == Antialiasing::kOn || (aa == Antialiasing::kAutomatic && !software) ? kMultisamples : 0;
  QSurfaceFormat format = window_->requestedFormat();
  if (format.samples() != multisamples_) {
    format.setSamples(multisamples_);
    window_->setFormat(format);
    QSurfaceFormat::setDefaultFormat(format);
  }
  // Wrap the default frame graph in a render capture (for PNG export).
  capture_ = new Qt3DRender::QRenderCapture;
  window_->activeFrameGraph()->setParent(capture_);
  window_->setActiveFrameGraph(capture_);
  container_ = QWidget::createWindowContainer(window_, this);
  container_->setMinimumSize(200, 150);
  container_->setFocusPolicy(Qt::StrongFocus);
  container_->installEventFilter(this);
  auto* lay = new QVBoxLayout(this);
  lay->setContentsMargins(0, 0, 0, 0);
  lay->setSpacing(0);
  lay->addWidget(container_, 1);
  // The legend and the scale, under the view (a native 3D window cannot be overlaid).
  legend_ = new QLabel(this);
  legend_->setObjectName(QStringLiteral("sceneLegend"));
  legend_->setWordWrap(true);
  legend_->setTextFormat(Qt::RichText);
  legend_->setContentsMargins(4, 2, 4, 2);
  QFont small = legend_->font();
  small.setPointSizeF(small.pointSizeF() * 0.85);
  legend_->setFont(small);
  lay->addWidget(legend_);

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
  ctrl->onUserMove = [this] { user_moved_ = true; };
  scene_lo_ = framed_lo_ = QVector3D(-1, -1, 0);
  scene_hi_ = framed_hi_ = QVector3D(1, 1, 2);
  updateLegend();
  resetView();
}

SceneView::~SceneView() = default;

bool SceneView::eventFilter(QObject* watched, QEvent* event) {
  if (watched == container_ && event->type() == QEvent::Resize && container_->height() > 0) {
    // The camera's aspect follows the view (a dock resized, a layout reset); the framing too,
    // unless the user placed the camera.
    window_->camera()->setAspectRatio(static_cast<float>(container_->width()) /
                                      static_cast<float>(container_->height()));
    if (!user_moved_ && !follow_) fitView();
  }
  return QWidget::eventFilter(watched, event);
}

void SceneView::buildStatic() {
  // Light from above and behind the default camera.
  auto* light_entity = new Qt3DCore::QEntity(root_);
  auto* light = new Qt3DRender::QDirectionalLight(light_entity);
  light->setWorldDirection(QVector3D(-0.3f, 0.5f, -1.0f));
  light->setIntensity(1.0f);
  light_entity->addComponent(light);

  // Ground grid and axes (their spacing follows the scene: buildGrid).
  grid_ = std::make_unique<LineGeometry>(root_, QColor(0xc8, 0xcc, 0xd2), false);
  // The x and y axes lie on the grid's lines through the origin: without depth of its own the
  // grid never hides them (they fought for the same depth, and an axis lost at most pixels).
  grid_->drawBeneath();
  const QColor axis_colors[3] = {QColor(220, 40, 40), QColor(40, 170, 40), QColor(40, 80, 220)};
  for (int a = 0; a < 3; ++a)
    axes_[a] = std::make_unique<LineGeometry>(root_, axis_colors[a], false);
  buildGrid(1.0f, 10);
  // The start (green) and the set-point target (orange), spheres sized to the scene.
  auto marker = [this](const QColor& c, Qt3DCore::QTransform*& tf) {
    auto* e = new Qt3DCore::QEntity(root_);
    auto* mesh = new Qt3DExtras::QSphereMesh(e);
    mesh->setRadius(1.0f);
    mesh->setRings(12);
    mesh->setSlices(16);
    tf = new Qt3DCore::QTransform(e);
    e->addComponent(mesh);
    e->addComponent(tf);
    e->addComponent(shaded(e, c));
    return e;
  };
  marker(QColor(0x2c, 0xa0, 0x2c), start_tf_);
  target_entity_ = marker(QColor(0xff, 0x8c, 0x1a), target_tf_);
  flown_line_ = std::make_unique<SegmentedLine>(root_, QColor(0x10, 0x6e, 0xd8), kMaxPathPoints);
  wind_line_ = std::make_unique<LineGeometry>(root_, QColor(0x94, 0x67, 0xbd), false);
  wind_line_->entity()->setEnabled(false);

  // The vehicle: rotors 1/3 on the body x axis (1 at +x, the nose), 2/4 on y (4 at +y), as the
  // mixer (3.4) places them.
  auto* posed = new Qt3DCore::QEntity(root_);
  vehicle_tf_ = new Qt3DCore::QTransform(posed);
  posed->addComponent(vehicle_tf_);
  posed->setObjectName(QStringLiteral("vehicle"));
  // The model under the pose, scaled up in large scenes so that it stays visible.
  auto* vehicle = new Qt3DCore::QEntity(posed);
  model_tf_ = new Qt3DCore::QTransform(vehicle);
  vehicle->addComponent(model_tf_);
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
  // The reference last, dashed (every other segment) as in the plots, and drawn over the flown
  // path and the vehicle: where the vehicle tracks it well the two coincide, and the reference
  // must stay visible (thin and grey, it hides little of the path).
  reference_ = std::make_unique<LineGeometry>(root_, QColor(0x90, 0x90, 0x90), false);
  reference_->drawOnTop();
  // The predicted horizon over everything too: it starts inside the vehicle.
  prediction_line_ = std::make_unique<LineGeometry>(root_, QColor(0xe6, 0x7e, 0x22), true);
  prediction_line_->drawOnTop();
  prediction_line_->entity()->setEnabled(false);
}

void SceneView::setPrediction(const Eigen::Matrix3Xd* pos_m) {
  if (pos_m)
    prediction_ = *pos_m;
  else
    prediction_.resize(3, 0);
  uploadPrediction();
}

void SceneView::setPredictionShown(bool on) {
  prediction_shown_ = on;
  uploadPrediction();
}

int SceneView::predictionPoints() const {
  return prediction_line_->entity()->isEnabled() ? prediction_line_->vertexCount() : 0;
}

void SceneView::uploadPrediction() {
  const int n = static_cast<int>(prediction_.cols());
  const bool on = prediction_shown_ && n >= 2;
  prediction_line_->entity()->setEnabled(on);
  if (!on) return;
  // Orange fading into the background colour along the horizon.
  const QVector3D from(0xe6 / 255.0f, 0x7e / 255.0f, 0x22 / 255.0f);
  const QVector3D bg =
      dark_ ? QVector3D(0x1e, 0x21, 0x24) / 255.0f : QVector3D(0xf4, 0xf6, 0xf8) / 255.0f;
  std::vector<QVector3D> pts, rgb;
  for (int j = 0; j < n; ++j) {
    pts.push_back(toQ(prediction_(0, j), prediction_(1, j), prediction_(2, j)));
    const float f = 0.8f * static_cast<float>(j) / static_cast<float>(n - 1);
    rgb.push_back(from * (1 - f) + bg * f);
  }
  prediction_line_->setPoints(pts, rgb);
}

bool SceneView::isSoftwareRenderer(const QString& gl_renderer) {
  for (const char* name :
       {"llvmpipe", "softpipe", "swrast", "SWR", "Software Rasterizer", "Microsoft Basic Render"})
    if (gl_renderer.contains(QLatin1String(name), Qt::CaseInsensitive)) return true;
  return false;
}

void SceneView::setPathBudget(std::size_t points) {
  path_budget_ = std::clamp<std::size_t>(points, 2, kMaxPathPoints);
}

void SceneView::clear(const Scenario& sc) {
  setPrediction(nullptr);
  // Sized once for the run's path (at most its budget; thinning keeps it there), as the
  // window's history is: no doubling of these vectors or of the line's buffers on the way.
  const std::size_t points = static_cast<std::size_t>(std::min(
      loggedRows(sc.duration_s, sc.log_interval_s) + 1, static_cast<double>(path_budget_)));
  flown_.clear();
  sizeFor(flown_, points);
  flown_uploaded_ = 0;
  flown_t_.clear();
  sizeFor(flown_t_, points);
  flown_e_.clear();
  sizeFor(flown_e_, points);
  flown_line_->reserve(points);
  duration_ = std::max(sc.duration_s, 1e-9);
  stride_ = 1;
  budget_ = path_budget_;
  seen_ = 0;
  path_dirty_ = true;
  path_box_ = false;
  setReference(sc);
  const InitialState& is = sc.initial_state;
  pose_pending_ = false;
  setPose(makeState(is.position_m, is.velocity_mps, is.euler_rad, is.euler_rates_radps));
  // The wind arrow, when a wind model is on: the constant part until the first sample.
  wind_on_ = sc.environment.windActive();
  const Eigen::Vector3d& w = sc.environment.wind_constant_mps;
  wind_ = toQ(w.x(), w.y(), w.z());
  updateWindArrow();
  resetView();
  redraw();
}

void SceneView::setReference(const Scenario& sc) {
  // Reference path, sampled analytically (none for open loop). PID runs track z only (x, y are
  // not controlled): their reference is the vertical through the start.
  std::vector<QVector3D> ref;
  const Eigen::Vector3d& p0 = sc.initial_state.position_m;
  if (sc.controller != ControllerType::kOpenLoop) {
    // A sample every kReferenceStep_s, within the point budget: 2000 samples over a 100 000 s
    // circle (one every 50 s, its period 40 s) drew chords across it, not the circle. At the
    // budget's end (beyond 2000 s of flight) the step grows with the duration.
    const double wanted = std::ceil(sc.duration_s / kReferenceStep_s);
    const int n = static_cast<int>(
        std::clamp(wanted, double{kMinReferencePoints}, double{kMaxReferencePoints}));
    ref.reserve(static_cast<std::size_t>(n) + 1);
    for (int i = 0; i <= n; ++i) {
      const ReferenceSample r = evaluateReference(sc.reference, sc.duration_s * i / n);
      if (sc.controller == ControllerType::kPid)
        ref.push_back(toQ(p0.x(), p0.y(), r.pos_m.z()));
      else
        ref.push_back(toQ(r.pos_m.x(), r.pos_m.y(), r.pos_m.z()));
    }
  }
  start_ = toQ(p0.x(), p0.y(), p0.z());
  has_target_ =
      sc.controller != ControllerType::kOpenLoop && sc.reference.type == ReferenceType::kSetpoint;
  if (has_target_) {
    const Eigen::Vector3d& t = sc.reference.setpoint.position_m;
    target_ = sc.controller == ControllerType::kPid ? toQ(p0.x(), p0.y(), t.z())
                                                    : toQ(t.x(), t.y(), t.z());
  }
  // The scene's box: the reference, the start, the target.
  QVector3D lo = start_, hi = start_;
  auto grow = [&](const QVector3D& p) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], p[a]);
      hi[a] = std::max(hi[a], p[a]);
    }
  };
  for (const QVector3D& p : ref)
    grow(p);
  if (has_target_) grow(target_);
  scene_lo_ = lo;
  scene_hi_ = hi;
  if (ref.size() < 2) ref = {start_, start_};
  if (ref.size() % 2) ref.pop_back();  // pairs of points: one dash each
  reference_->setPoints(ref);
  reference_points_ = std::move(ref);

  target_entity_->setEnabled(has_target_);
  start_tf_->setTranslation(start_);
  target_tf_->setTranslation(has_target_ ? target_ : start_);
  applyScale(lo, hi);
}

void SceneView::applyScale(const QVector3D& lo, const QVector3D& hi) {
  // Sizes follow what is framed: the grid spacing (1-2-5 m) and reach, the markers, the vehicle.
  const float extent = std::max({hi.x() - lo.x(), hi.y() - lo.y(), hi.z() - lo.z(), 1.0f});
  float step = 1;
  while (extent / step > 12)
    step *= (static_cast<int>(std::lround(std::log10(step) * 3)) % 3 == 1) ? 2.5f : 2.0f;
  const float reach = std::max(
      {std::abs(lo.x()), std::abs(hi.x()), std::abs(lo.y()), std::abs(hi.y()), 10.0f * step});
  const int half_lines = static_cast<int>(std::ceil(reach / step)) + 1;
  if (step != grid_step_ || half_lines != grid_half_lines_) buildGrid(step, half_lines);
  const float r = std::max(0.06f, 0.012f * extent);
  start_tf_->setScale(r);
  target_tf_->setScale(r * 1.3f);
  vehicle_scale_ = std::clamp(std::round(extent / 6.0f), 1.0f, 50.0f);
  model_tf_->setScale(vehicle_scale_);
  updateLegend();
}

void SceneView::buildGrid(float step, int half_lines) {
  grid_step_ = step;
  grid_half_lines_ = half_lines;
  const float h = step * half_lines;
  std::vector<QVector3D> g;
  for (int i = -half_lines; i <= half_lines; ++i) {
    const float v = step * i;
    g.push_back(QVector3D(v, -h, 0));
    g.push_back(QVector3D(v, h, 0));
    g.push_back(QVector3D(-h, v, 0));
    g.push_back(QVector3D(h, v, 0));
  }
  grid_->setPoints(g);
  for (int a = 0; a < 3; ++a) {
    QVector3D e;
    e[a] = step;  // each axis is one grid step long
    axes_[a]->setPoints({QVector3D(), e});
  }
}

void SceneView::setDark(bool dark) {
  dark_ = dark;
  window_->defaultFrameGraph()->setClearColor(dark ? QColor(0x1e, 0x21, 0x24)
                                                   : QColor(0xf4, 0xf6, 0xf8));
  // Lines that keep their contrast on either background.
  grid_->setColor(dark ? QColor(0x4a, 0x50, 0x58) : QColor(0xc8, 0xcc, 0xd2));
  reference_->setColor(dark ? QColor(0xb0, 0xb0, 0xb0) : QColor(0x90, 0x90, 0x90));
  flown_line_->setColor(dark ? QColor(0x5a, 0xa9, 0xff) : QColor(0x10, 0x6e, 0xd8));
  if (colouring_ != PathColour::kSolid) {
    flown_uploaded_ = 0;  // keeps its colour map: recoloured whole
    uploadFlown();
  }
  if (prediction_line_) uploadPrediction();  // fades into the new background
}

QString SceneView::legendText() const {
  return legend_->text();
}

void SceneView::updateLegend() {
  QString step = QString::number(static_cast<double>(grid_step_), 'g', 3);
  QString flown = tr("<span style=\"color:#106ed8\">━</span> flown");
  if (colouring_ != PathColour::kSolid) {
    // The colour map as a gradient of five dashes, with its range.
    QString ramp;
    for (int i = 0; i <= 4; ++i)
      ramp += QStringLiteral("<span style=\"color:%1\">━</span>").arg(colourMap(i / 4.0).name());
    flown = colouring_ == PathColour::kTime
                ? tr("flown %1 time 0 → %2 s").arg(ramp).arg(duration_, 0, 'g', 4)
                : tr("flown %1 |e| 0 → %2 m").arg(ramp).arg(colour_top_, 0, 'g', 3);
  }
  // A long run's path is thinned to its budget (pathBudget()); the plots keep every row.
  if (stride_ > 1) flown += tr(" (a point every %1 logged rows)").arg(stride_);
  QString text = tr("grid %1 m; axes %1 m: <span style=\"color:#dc2828\">x</span> "
                    "<span style=\"color:#28aa28\">y</span> <span style=\"color:#2850dc\">z</span> "
                    "&nbsp; %2 &nbsp; "
                    "<span style=\"color:#909090\">╌</span> reference (on top) &nbsp; "
                    "<span style=\"color:#2ca02c\">●</span> start")
                     .arg(step, flown);
  if (has_target_) text += tr(" &nbsp; <span style=\"color:#ff8c1a\">●</span> target");
  if (wind_on_)
    text += tr(" &nbsp; <span style=\"color:#9467bd\">➝</span> wind %1 m/s")
                .arg(static_cast<double>(wind_.length()), 0, 'f', 1);
  if (vehicle_scale_ > 1)
    text += tr(" &nbsp; vehicle drawn %1× size").arg(static_cast<double>(vehicle_scale_));
  legend_->setText(text);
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

void SceneView::append(std::span<const Sample> batch) {
  for (const Sample& smp : batch) {
    if (seen_++ % stride_ != 0) continue;
    if (flown_.size() >= budget_) {
      keepEveryOther(flown_);
      flown_uploaded_ = 0;  // every other point gone: uploaded whole next time
      keepEveryOther(flown_t_);
      keepEveryOther(flown_e_);
      stride_ *= 2;
      legend_stale_ = true;  // it says which rows the path keeps
    }
    const QVector3D p = toQ(smp.s[ix::x], smp.s[ix::y], smp.s[ix::z]);
    flown_.push_back(p);
    static const SignalInfo* const e_norm = findSignal("e_norm");
    flown_t_.push_back(static_cast<float>(smp.t));
    flown_e_.push_back(static_cast<float>(e_norm->value(smp)));
    if (!path_box_) {
      path_lo_ = path_hi_ = p;
      path_box_ = true;
    }
    for (int a = 0; a < 3; ++a) {
      path_lo_[a] = std::min(path_lo_[a], p[a]);
      path_hi_[a] = std::max(path_hi_[a], p[a]);
    }
    path_dirty_ = true;
  }
  if (!batch.empty()) {
    // The vehicle and the wind arrow move at the next redraw: a change of the scene asks Qt 3D
    // for a frame, and a repaint in slices (MainWindow::repaintSlice) appends several times
    // before it draws once (with a software rasterizer a frame takes 13-19 ms of this thread).
    pending_pose_ = batch.back().s;
    pose_pending_ = true;
    const State& s = pending_pose_;
    last_vehicle_ = toQ(s[ix::x], s[ix::y], s[ix::z]);
    if (wind_on_) {
      const Eigen::Vector3d& w = batch.back().wind;
      wind_ = toQ(w.x(), w.y(), w.z());
    }
  }
}

bool SceneView::windArrowVisible() const {
  return wind_line_->entity()->isEnabled();
}

void SceneView::updateWindArrow() {
  // From the vehicle downwind: 0.5 m per m/s (times the vehicle's drawing scale), with a head of
  // two strokes at +-25 degrees in the vertical plane of the arrow (or the x-z plane).
  const float speed = wind_.length();
  wind_line_->entity()->setEnabled(wind_on_ && speed > 1e-6f);
  if (!wind_line_->entity()->isEnabled()) return;
  const QVector3D dir = wind_ / speed;
  const QVector3D tail = last_vehicle_;
  const QVector3D tip = tail + dir * (0.5f * speed * vehicle_scale_);
  QVector3D side = QVector3D::crossProduct(dir, QVector3D(0, 0, 1));
  if (side.length() < 1e-3f) side = QVector3D(1, 0, 0);
  side.normalize();
  const float head = std::min(0.3f * vehicle_scale_, 0.35f * (tip - tail).length());
  const QVector3D back = -dir * head * 0.906f, out = side * head * 0.423f;  // cos/sin 25 deg
  wind_line_->setPoints({tail, tip, tip, tip + back + out, tip, tip + back - out});
  updateLegend();
}

void SceneView::redraw() {
  if (path_dirty_) {
    uploadFlown();
    path_dirty_ = false;
  }
  if (legend_stale_) {
    updateLegend();
    legend_stale_ = false;
  }
  if (pose_pending_) {
    setPose(pending_pose_);
    if (wind_on_) updateWindArrow();
    pose_pending_ = false;
  }
  if (follow_) {
    Qt3DRender::QCamera* cam = window_->camera();
    const QVector3D offset = cam->position() - cam->viewCenter();
    setCamera(last_vehicle_, last_vehicle_ + offset);
  } else if (!user_moved_ && path_box_) {
    // The flown path left the framed box: frame again (unless the user placed the camera).
    bool outside = false;
    for (int a = 0; a < 3; ++a)
      outside = outside || path_lo_[a] < framed_lo_[a] || path_hi_[a] > framed_hi_[a];
    if (outside) fitView();
  }
}

void SceneView::setCamera(const QVector3D& center, const QVector3D& position) {
  Qt3DRender::QCamera* cam = window_->camera();
  cam->setUpVector(QVector3D(0, 0, 1));
  cam->setViewCenter(center);
  cam->setPosition(position);
}

void SceneView::fitView() {
  QVector3D lo = scene_lo_, hi = scene_hi_;
  if (path_box_)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], path_lo_[a]);
      hi[a] = std::max(hi[a], path_hi_[a]);
    }
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::min(lo[a], last_vehicle_[a]);
    hi[a] = std::max(hi[a], last_vehicle_[a]);
  }
  // A margin, so that a path growing a little does not refit at every batch.
  const QVector3D pad = (hi - lo) * 0.1f + QVector3D(0.3f, 0.3f, 0.3f);
  framed_lo_ = lo - pad;
  framed_hi_ = hi + pad;
  applyScale(lo, hi);
  const QVector3D center = (lo + hi) / 2;
  const float radius = std::max(0.5f * (hi - lo).length() + 0.3f * vehicle_scale_, 1.0f);
  // The sphere around the box fits the narrower of the two fields of view.
  Qt3DRender::QCamera* cam = window_->camera();
  const float vfov = cam->fieldOfView() * 3.14159265f / 180.0f;
  const float aspect = std::max(cam->aspectRatio(), 0.1f);
  const float half = std::min(vfov / 2, std::atan(std::tan(vfov / 2) * aspect));
  const float distance = radius / std::sin(half) * 1.05f;
  const QVector3D dir = QVector3D(1.1f, -1.6f, 0.9f).normalized();
  cam->setFarPlane(std::max(2000.0f, 4 * distance));
  setCamera(center, center + dir * distance);
}

QVector3D SceneView::project(const QVector3D& world) const {
  Qt3DRender::QCamera* cam = window_->camera();
  const QVector4D clip = cam->projectionMatrix() * cam->viewMatrix() * QVector4D(world, 1.0f);
  if (clip.w() <= 0) return QVector3D(0, 0, 2);  // behind the camera
  return clip.toVector3D() / clip.w();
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

QColor SceneView::colourMap(double u) {
  // Five stops of matplotlib's viridis (perceptually uniform, readable in grey), linear between.
  static const QColor stops[] = {QColor(0x44, 0x01, 0x54), QColor(0x3b, 0x52, 0x8b),
                                 QColor(0x21, 0x91, 0x8c), QColor(0x5e, 0xc9, 0x62),
                                 QColor(0xfd, 0xe7, 0x25)};
  if (!(u >= 0)) u = 0;  // NaN too
  u = std::min(u, 1.0) * 4;
  const int i = std::min(3, static_cast<int>(u));
  const double f = u - i;
  auto mix = [f](int a, int b) { return static_cast<int>(std::lround(a + (b - a) * f)); };
  return QColor(mix(stops[i].red(), stops[i + 1].red()),
                mix(stops[i].green(), stops[i + 1].green()),
                mix(stops[i].blue(), stops[i + 1].blue()));
}

void SceneView::uploadFlown() {
  // The points up to flown_uploaded_ are on the line already (nothing thinned, cleared or
  // recoloured since): only the new ones go (LineGeometry::extend), unless the colour map's
  // top moved.
  const std::size_t from = std::exchange(flown_uploaded_, 0);
  if (flown_.size() < 2) {
    const QVector3D p = flown_.empty() ? last_vehicle_ : flown_.front();
    flown_line_->setPoints({p, p});
    return;
  }
  const bool continues = from >= 2 && from <= flown_.size();
  flown_uploaded_ = flown_.size();
  if (colouring_ == PathColour::kSolid) {
    if (!continues || !flown_line_->extend(flown_)) flown_line_->setPoints(flown_);
    return;
  }
  // By time over the run's duration; by |e| over 0 .. its largest value so far (grey where the
  // run tracks no position: open loop).
  const std::vector<float>& v = colouring_ == PathColour::kTime ? flown_t_ : flown_e_;
  double top = colouring_ == PathColour::kTime ? duration_ : 0;
  if (colouring_ == PathColour::kError)
    for (float e : v)
      if (e > top) top = e;
  const auto colours = [&](std::size_t first) {
    std::vector<QVector3D> rgb(flown_.size() - first);
    for (std::size_t i = first; i < flown_.size(); ++i) {
      const QColor c =
          std::isnan(v[i]) ? QColor(0x90, 0x90, 0x90) : colourMap(top > 0 ? v[i] / top : 0.0);
      rgb[i - first] = rgbOf(c);
    }
    return rgb;
  };
  const bool same_map = top == colour_top_;
  if (!(continues && same_map &&
        (from == flown_.size() || flown_line_->extend(flown_, colours(from)))))
    flown_line_->setPoints(flown_, colours(0));
  if (top != colour_top_) {
    colour_top_ = top;
    updateLegend();  // the range it states
  }
}

void SceneView::setPathColour(PathColour c) {
  if (c == colouring_) return;
  colouring_ = c;
  flown_uploaded_ = 0;                          // every point recoloured
  if (c == PathColour::kSolid) setDark(dark_);  // back to the theme's colour
  uploadFlown();
  updateLegend();
}

const std::vector<QVector3D>& SceneView::flownColours() const {
  return flown_line_->colors();
}

bool SceneView::referenceOnTop() const {
  return reference_->drawnOnTop();
}

void SceneView::setFollow(bool follow) {
  follow_ = follow;
  redraw();
}

void SceneView::resetView() {
  user_moved_ = false;
  fitView();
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
