#pragma once
// The 3D view (Qt 3D): ground grid and axes, the reference path, the flown path and the vehicle
// (two arms, four rotors, rotor 1 in red marks the nose) posed by position and attitude.
// Left drag orbits about the world z axis, right drag pans, the wheel zooms; "follow" keeps the
// vehicle at the view centre. World frame z-up, as in the model.

#include <QMatrix4x4>
#include <QVector3D>
#include <QWidget>
#include <memory>
#include <vector>

#include "quadtrack/scenario.h"
#include "quadtrack/simulation.h"

namespace Qt3DCore {
class QEntity;
class QTransform;
class QBuffer;
class QAttribute;
}  // namespace Qt3DCore
namespace Qt3DRender {
class QGeometryRenderer;
class QRenderCapture;
class QCamera;
}  // namespace Qt3DRender
namespace Qt3DExtras {
class Qt3DWindow;
}

namespace quadtrack::ui {

/// A polyline whose vertices live in one Qt 3D buffer, re-uploaded on update().
class LineGeometry {
 public:
  LineGeometry(Qt3DCore::QEntity* parent, const QColor& color, bool strip);
  void setPoints(const std::vector<QVector3D>& pts);
  int vertexCount() const;
  Qt3DCore::QEntity* entity() const { return entity_; }

 private:
  Qt3DCore::QEntity* entity_;
  Qt3DCore::QBuffer* buffer_;
  Qt3DCore::QBuffer* color_buffer_;
  Qt3DCore::QAttribute* attribute_;
  Qt3DCore::QAttribute* color_attribute_;
  QColor color_;
  Qt3DRender::QGeometryRenderer* renderer_;
};

class SceneView : public QWidget {
  Q_OBJECT
 public:
  explicit SceneView(QWidget* parent = nullptr);
  ~SceneView() override;

  /// New run: reference path from the scenario, empty flown path, vehicle at the start.
  void clear(const Scenario& scenario);
  /// Redraws the reference path only (a reference edit during a run).
  void setReference(const Scenario& scenario);
  /// New samples (the flown path grows; the vehicle takes the last pose). Cheap.
  void append(const std::vector<Sample>& batch);
  /// Uploads the flown path and moves the camera when following.
  void redraw();

  /// Flown paths of pinned runs, each in its colour.
  void setOverlays(const std::vector<std::pair<std::vector<QVector3D>, QColor>>& paths);
  int overlayCount() const { return static_cast<int>(overlays_.size()); }

  void setFollow(bool follow);
  bool follow() const { return follow_; }
  void resetView();

  /// Scene model, for tests and for the status bar.
  int flownPathPoints() const;
  int referencePathPoints() const;
  /// The vehicle entity's transform (body to world, positioned).
  QMatrix4x4 vehicleTransform() const;
  /// Flown path points held in the scene (decimated beyond kMaxPathPoints).
  const std::vector<QVector3D>& flownPath() const { return flown_; }

  /// Renders the view to a PNG file (needs a real display; under the offscreen platform
  /// nothing is drawn). Returns an empty string on success, else the reason.
  QString exportPng(const QString& path);
  Qt3DExtras::Qt3DWindow* window3d() const { return window_; }
  QWidget* container() const { return container_; }

  static constexpr std::size_t kMaxPathPoints = 200000;

 private:
  void setPose(const State& s);
  void buildStatic();

  Qt3DExtras::Qt3DWindow* window_;
  QWidget* container_;
  Qt3DCore::QEntity* root_;
  Qt3DCore::QTransform* vehicle_tf_;
  Qt3DRender::QRenderCapture* capture_;
  // The wrappers are owned here; their entities belong to the Qt 3D scene under root_.
  std::unique_ptr<LineGeometry> grid_;
  std::unique_ptr<LineGeometry> axes_[3];
  std::unique_ptr<LineGeometry> reference_;
  std::unique_ptr<LineGeometry> flown_line_;
  std::vector<QVector3D> flown_;
  std::vector<std::unique_ptr<LineGeometry>> overlays_;
  std::size_t stride_ = 1, seen_ = 0;
  bool path_dirty_ = false;
  bool follow_ = false;
  QVector3D home_pos_, home_center_, last_vehicle_;
};

}  // namespace quadtrack::ui
