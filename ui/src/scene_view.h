#pragma once
// The 3D view (Qt 3D): ground grid and axes, the reference path, the flown path and the vehicle
// (two arms, four rotors, rotor 1 in red marks the nose) posed by position and attitude.
// Left drag orbits about the world z axis, right drag pans, the wheel zooms; "follow" keeps the
// vehicle at the view centre. World frame z-up, as in the model.

#include <QLabel>
#include <QMatrix4x4>
#include <QVector3D>
#include <QWidget>
#include <memory>
#include <span>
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
class QMaterial;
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
  /// Points with a colour each (RGB in [0, 1], as many as points).
  void setPoints(const std::vector<QVector3D>& pts, const std::vector<QVector3D>& rgb);
  /// `n` points from `pts`, with a colour each from `rgb` (or in the line's colour when null).
  void setPoints(const QVector3D* pts, std::size_t n, const QVector3D* rgb);
  /// The line `pts` when it only grew since it was last uploaded: its first vertexCount()
  /// points are the ones uploaded (the caller knows; the last of them is checked), and
  /// `new_rgb` colours the new points when the line has a colour per point (empty when it is
  /// in one colour). Only the new points are converted and sent (QBuffer::updateData into
  /// room the buffers keep beyond the line's end; past that room, a whole upload with room
  /// for twice the points). False, and nothing changed, when `pts` does not continue the line
  /// as uploaded (then setPoints). A flown path of a 1-hour run took a whole upload of
  /// ~180 000 points at every repaint (~3 ms).
  bool extend(const std::vector<QVector3D>& pts, const std::vector<QVector3D>& new_rgb = {});
  /// Appends `n` points to the line as uploaded (extend() without its check), with a colour
  /// each from `rgb` when the line has a colour per point (then `rgb` is not null).
  void appendPoints(const QVector3D* pts, std::size_t n, const QVector3D* rgb);
  /// Sizes the line once for `points` vertices (e.g. a run's whole flown path): its vectors and,
  /// from its next whole upload on, its buffers' room hold them, so that extend() neither
  /// reallocates nor uploads it whole again on the way there (a doubling's copy of fresh memory
  /// cost 4-20 ms of a repaint near 100 000 points). Memory sized by a much longer line before
  /// is given back at that upload.
  void reserve(std::size_t points);
  /// A new colour for every vertex (the points are kept).
  void setColor(const QColor& color);
  /// Drawn over everything before it, whatever its depth (no depth test, no depth write): the
  /// reference stays visible where the flown path covers it. Create such lines last.
  void drawOnTop();
  /// Writes no depth: a line drawn at the same depth (an axis on a grid line) is not hidden by
  /// this one, whichever is drawn first; what lies in front still hides it.
  void drawBeneath();
  bool drawnOnTop() const { return on_top_; }
  int vertexCount() const;
  /// Vertices the buffers have room for (for tests).
  std::size_t room() const { return room_; }
  /// The colours uploaded, RGB in [0, 1] (for tests).
  const std::vector<QVector3D>& colors() const { return rgb_; }
  /// The vertices' positions and colours as the buffers hold them, the drawn ones (for tests).
  std::vector<QVector3D> bufferPoints() const;
  std::vector<QVector3D> bufferColours() const;
  Qt3DCore::QEntity* entity() const { return entity_; }

 private:
  Qt3DCore::QEntity* entity_;
  Qt3DCore::QBuffer* buffer_;
  Qt3DCore::QBuffer* color_buffer_;
  Qt3DCore::QAttribute* attribute_;
  Qt3DCore::QAttribute* color_attribute_;
  QColor color_;
  std::vector<QVector3D> rgb_;
  std::vector<QVector3D> pts_;  // as uploaded
  std::size_t room_ = 0;        // vertices the buffers hold (>= pts_.size())
  std::size_t reserved_ = 0;    // room a whole upload keeps at least (reserve())
  bool uniform_ = true;         // every vertex in color_
  Qt3DRender::QGeometryRenderer* renderer_;
  Qt3DRender::QMaterial* material_;
  bool on_top_ = false;
  /// Uploads pts_ and rgb_ whole, into buffers with room for `room` vertices.
  void upload(std::size_t room);
};

/// A long polyline as consecutive LineGeometry segments of at most kSegmentPoints vertices, each
/// beginning at the last vertex of the one before (a line strip drawn in pieces covers the same
/// pixels: the joint is drawn once, by the segment it starts). Growing the line touches its last
/// segment only: a partial update copies at most one segment's buffers (Qt 3D shares a buffer's
/// data with its backend after a whole upload, so its first partial update copies the buffer),
/// and no whole upload is larger than a segment. 4 096 vertices (48 KiB a buffer) measured faster
/// than 16 384 (1-hour circle, six interleaved pairs: p99 9.0-15.0 against 13.3-23.8 ms): each
/// buffer and its copies stay below glibc's mapping threshold (128 KiB), so they can reuse the
/// heap's pages instead of mapping fresh ones. One buffer for a 1-hour flown path cost a 4-21 ms
/// copy of fresh memory at each doubling of its room, or 12 ms twice at the run's start when
/// sized once for the whole run (docs/architecture.md). The segments for `max_points` are
/// created up front (the draw order: before any line drawn on top) and disabled while unused.
class SegmentedLine {
 public:
  static constexpr std::size_t kSegmentPoints = 4096;
  SegmentedLine(Qt3DCore::QEntity* parent, const QColor& color, std::size_t max_points);
  void setPoints(const std::vector<QVector3D>& pts);
  void setPoints(const std::vector<QVector3D>& pts, const std::vector<QVector3D>& rgb);
  /// As LineGeometry::extend: `pts` continues the line as uploaded, `new_rgb` colours the new
  /// points when the line has a colour per point. False, and nothing changed, otherwise.
  bool extend(const std::vector<QVector3D>& pts, const std::vector<QVector3D>& new_rgb = {});
  /// The whole line's own copies are sized once for `points` (see LineGeometry::reserve).
  void reserve(std::size_t points);
  void setColor(const QColor& color);
  /// Vertices of the whole line (each joint once).
  int vertexCount() const;
  /// The colours uploaded, RGB in [0, 1] (for tests).
  const std::vector<QVector3D>& colors() const { return rgb_; }
  /// The whole line as its segments' buffers hold it, each joint once (for tests).
  std::vector<QVector3D> bufferPoints() const;
  std::vector<QVector3D> bufferColours() const;
  /// Segments drawn now, and each one (for tests).
  std::size_t segmentsInUse() const { return used_; }
  const LineGeometry& segment(std::size_t i) const { return *segments_[i]; }
  /// Segments a line of `points` vertices takes: segment i holds the vertices
  /// [i (K - 1), i (K - 1) + K) of the line (K = kSegmentPoints).
  static std::size_t segmentsFor(std::size_t points);

 private:
  LineGeometry& segmentAt(std::size_t i);
  void use(std::size_t segments);
  void uploadFrom(std::size_t first_segment);

  Qt3DCore::QEntity* parent_;
  QColor color_;
  std::vector<std::unique_ptr<LineGeometry>> segments_;
  std::size_t used_ = 0;
  std::vector<QVector3D> pts_, rgb_;  // the whole line as uploaded
  bool uniform_ = true;
};

class SceneView : public QWidget {
  Q_OBJECT
 public:
  /// Multisampled antialiasing of the 3D view (its lines and edges). Chosen when the view is
  /// made: a GL surface's sample count is fixed once its window exists.
  enum class Antialiasing {
    kAutomatic,  ///< on, unless the renderer is a software one (isSoftwareRenderer)
    kOn,         ///< kMultisamples samples a pixel, whatever draws
    kOff,        ///< one sample a pixel
  };
  /// Samples a pixel when antialiasing is on (Qt 3D's Qt3DWindow asks for as many).
  static constexpr int kMultisamples = 4;

  explicit SceneView(QWidget* parent = nullptr, Antialiasing aa = Antialiasing::kAutomatic);
  ~SceneView() override;

  /// New run: reference path from the scenario, empty flown path, vehicle at the start.
  void clear(const Scenario& scenario);
  /// Redraws the reference path only (a reference edit during a run).
  void setReference(const Scenario& scenario);
  /// New samples (the flown path grows; the vehicle takes the last pose). Cheap.
  void append(std::span<const Sample> batch);
  void append(const std::vector<Sample>& batch) { append(std::span<const Sample>(batch)); }
  /// Uploads the flown path and moves the camera when following.
  void redraw();

  /// How the flown path is coloured: one colour, by time (start to end of the run) or by the
  /// tracking error |e| (0 to its largest value so far), on a perceptual blue-green-yellow map.
  enum class PathColour { kSolid, kTime, kError };
  void setPathColour(PathColour c);
  PathColour pathColour() const { return colouring_; }
  /// The colour map at u in [0, 1] (viridis-like: dark blue, teal, green, yellow).
  static QColor colourMap(double u);
  /// The colours of the flown path's points as uploaded (for tests).
  const std::vector<QVector3D>& flownColours() const;
  /// Whether the reference is drawn over the flown path (for tests).
  bool referenceOnTop() const;

  /// The E-SSPC's predicted positions (docs/model.md §15.3) as a line from the vehicle that
  /// fades into the background with the step; nullptr or an empty matrix hides it.
  void setPrediction(const Eigen::Matrix3Xd* pos_m);
  void setPredictionShown(bool on);
  bool predictionShown() const { return prediction_shown_; }
  /// Vertices of the prediction line as uploaded (0 when hidden; for tests).
  int predictionPoints() const;
  /// Flown paths of pinned runs, each in its colour.
  void setOverlays(const std::vector<std::pair<std::vector<QVector3D>, QColor>>& paths);
  int overlayCount() const { return static_cast<int>(overlays_.size()); }

  void setFollow(bool follow);
  bool follow() const { return follow_; }
  /// Frames what matters: the reference, the flown path, the start, the target and the vehicle
  /// (and forgets that the user moved the camera, so the view refits as the path grows).
  void resetView();
  /// Whether the user moved the camera since the last reset (then the view no longer refits).
  bool userMovedCamera() const { return user_moved_; }
  /// Where a world point lands in the view, in normalised device coordinates (x, y in [-1, 1]
  /// when inside the viewport; z > 1 or w <= 0 behind the camera). For tests.
  QVector3D project(const QVector3D& world) const;
  /// The start and the target markers (the target exists for set points only).
  QVector3D startMarker() const { return start_; }
  bool hasTarget() const { return has_target_; }
  QVector3D targetMarker() const { return target_; }
  /// Poses the vehicle at a stored state (replay); the next live sample poses it again.
  void showPose(const State& s) {
    pose_pending_ = false;  // the replay poses it now
    setPose(s);
  }
  /// The vehicle's last position: of the last row appended (posed at the next redraw()).
  QVector3D vehiclePosition() const { return last_vehicle_; }
  /// A dark or light background.
  void setDark(bool dark);
  /// The wind at the vehicle as drawn (world frame, m/s; zero and hidden without a wind model).
  QVector3D windShown() const { return wind_on_ ? wind_ : QVector3D(); }
  bool windArrowVisible() const;
  /// The legend under the view ("grid 1 m, ..."), for tests.
  QString legendText() const;

  /// Scene model, for tests and for the status bar.
  int flownPathPoints() const;
  int referencePathPoints() const;
  /// The reference path's points, in pairs (a dash each; world frame, metres).
  const std::vector<QVector3D>& referencePath() const { return reference_points_; }
  /// Samples of the reference path: one every kReferenceStep_s of flight, at least
  /// kMinReferencePoints and at most kMaxReferencePoints (then evenly over the run).
  static constexpr double kReferenceStep_s = 0.02;
  static constexpr int kMinReferencePoints = 2000, kMaxReferencePoints = 100000;
  /// The vehicle entity's transform (body to world, positioned).
  QMatrix4x4 vehicleTransform() const;
  /// Flown path points held in the scene (thinned beyond pathBudget()).
  const std::vector<QVector3D>& flownPath() const { return flown_; }
  /// The flown path keeps every stride-th logged row (1 until the path outgrows its budget).
  std::size_t flownPathStride() const { return stride_; }
  /// The flown path's line (for tests).
  const SegmentedLine& flownLine() const { return *flown_line_; }

  /// Renders the view to a PNG file (needs a real display; under the offscreen platform
  /// nothing is drawn). Returns an empty string on success, else the reason.
  QString exportPng(const QString& path);
  Qt3DExtras::Qt3DWindow* window3d() const { return window_; }
  QWidget* container() const { return container_; }
  /// The ground grid's spacing [m]; each axis is one step long.
  float gridStep() const { return grid_step_; }

  /// The flown path's points at most, drawn by a GPU: past them the path keeps every other point
  /// (and then every other again), as the plots decimate what they cannot show.
  static constexpr std::size_t kMaxPathPoints = 200000;
  /// The same under a software rasterizer (Mesa's llvmpipe: no GPU, a virtual machine, Xvfb).
  /// Qt 3D draws on the window's thread, and there a frame of a 1-hour run's 180 000-point path
  /// took 29-37 ms, of a 22 500-point one 13-19 ms (Xvfb, 2 cores). The event loop's p99 over the
  /// 1-hour circle at maximum speed went from 58-106 ms to 22-47 ms (median ~28 ms, 13 runs).
  /// At 0.01 s rows this thins runs longer than 250 s. The 1-hour circle (§5.3: 0.5 m radius,
  /// 2 m in z, 40 s a lap) then keeps a point every 0.16 s, at most 5 cm apart, and a chord
  /// leaves the path by at most ~3 mm (at its tightest bend, 0.125 m in radius).
  static constexpr std::size_t kSoftwarePathPoints = 25000;
  /// True when a GL_RENDERER string names a software rasterizer (llvmpipe, softpipe, swrast,
  /// SWR, Microsoft's basic renderer).
  static bool isSoftwareRenderer(const QString& gl_renderer);
  /// Qt 3D's GL_RENDERER, read from its render capabilities when the view was made (empty
  /// where it had no GL context, e.g. offscreen, where nothing is drawn).
  const QString& renderer() const { return renderer_; }
  /// The sample count the 3D view's surface asked for: kMultisamples, or 0 (no multisampling).
  /// With Antialiasing::kAutomatic 0 under a software renderer: there a 4-sample frame of the
  /// 1-hour circle's view (420 x 827 px) took ~20-30 ms of rasterizing, and the event loop's p99
  /// at maximum speed was 33-50 ms under Xvfb; with one sample it is 11-20 ms.
  int multisamples() const { return multisamples_; }
  /// The flown path's budget: kSoftwarePathPoints when Qt 3D's renderer is a software one (read
  /// from its render capabilities when the view is made), else kMaxPathPoints.
  std::size_t pathBudget() const { return path_budget_; }
  /// Sets the budget (at most kMaxPathPoints) from the next run on (clear()); for tests.
  void setPathBudget(std::size_t points);

 protected:
  bool eventFilter(QObject* watched, QEvent* event) override;

 private:
  void setPose(const State& s);
  void buildStatic();
  void buildGrid(float step, int half_lines);
  void applyScale(const QVector3D& lo, const QVector3D& hi);
  void fitView();
  void setCamera(const QVector3D& center, const QVector3D& position);
  void updateLegend();

  Qt3DExtras::Qt3DWindow* window_;
  QWidget* container_;
  Qt3DCore::QEntity* root_;
  Qt3DCore::QTransform* vehicle_tf_;
  Qt3DRender::QRenderCapture* capture_;
  // The wrappers are owned here; their entities belong to the Qt 3D scene under root_.
  std::unique_ptr<LineGeometry> grid_;
  std::unique_ptr<LineGeometry> axes_[3];
  std::unique_ptr<LineGeometry> reference_;
  std::unique_ptr<SegmentedLine> flown_line_;
  std::unique_ptr<LineGeometry> wind_line_;  // the wind arrow at the vehicle
  std::unique_ptr<LineGeometry> prediction_line_;
  Eigen::Matrix3Xd prediction_;
  bool prediction_shown_ = true;
  void uploadPrediction();
  bool wind_on_ = false;
  QVector3D wind_;
  void updateWindArrow();
  std::vector<QVector3D> flown_;
  std::vector<QVector3D> reference_points_;  ///< as drawn (referencePath())
  std::vector<float> flown_t_, flown_e_;     // time and |e| of each flown point (NaN: no error)
  PathColour colouring_ = PathColour::kSolid;
  double duration_ = 1;
  bool dark_ = false;
  double colour_top_ = 0;  // the value at the top of the colour map now
  void uploadFlown();
  std::vector<std::unique_ptr<LineGeometry>> overlays_;
  std::size_t stride_ = 1, seen_ = 0;
  std::size_t path_budget_ = kMaxPathPoints;
  QString renderer_;
  int multisamples_ = kMultisamples;
  std::size_t budget_ = kMaxPathPoints;  // the budget of the run on show (path_budget_ at clear)
  bool legend_stale_ = false;
  State pending_pose_ = State::Zero();  // the last appended row's state, posed at redraw()
  bool pose_pending_ = false;
  bool path_dirty_ = false;
  std::size_t flown_uploaded_ = 0;  // flown_'s points on flown_line_ as they are (0: upload all)
  bool follow_ = false;
  QVector3D last_vehicle_;
  // Framing: the box of the reference, the start and the target; the flown path's box; the box
  // the camera frames now.
  QVector3D scene_lo_, scene_hi_, path_lo_, path_hi_, framed_lo_, framed_hi_;
  bool path_box_ = false;
  bool user_moved_ = false;
  bool moving_camera_ = false;  // our own camera moves are not the user's
  QVector3D start_, target_;
  bool has_target_ = false;
  Qt3DCore::QTransform* start_tf_ = nullptr;
  Qt3DCore::QTransform* target_tf_ = nullptr;
  Qt3DCore::QEntity* target_entity_ = nullptr;
  Qt3DCore::QTransform* model_tf_ =
      nullptr;  // the vehicle model's scale (drawn enlarged in big scenes)
  float vehicle_scale_ = 1, grid_step_ = 1;
  int grid_half_lines_ = 0;
  QLabel* legend_ = nullptr;
};

}  // namespace quadtrack::ui
