#pragma once
#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/vehicle_state.h"
#include "sim/road_frame.h"
#include "sim/simulation.h"

namespace iaknn::eval {

// Everything one video frame shows, in the network frame (x along the road,
// y to the left, metres). Built by the online loop while it runs and by
// `iaknn render` from a finished run; the renderer only draws it. OpenCV
// stays out of this header.
struct RenderVehicle {
  std::int64_t id = -1;
  double cx_m = 0.0, cy_m = 0.0;  // centre
  double heading_rad = 0.0;       // CCW from +x
  double length_m = 0.0, width_m = 0.0;
  VehicleClass vclass = VehicleClass::kCar;
  bool hov = false;
};

struct RenderPrediction {
  std::string model;
  std::vector<sim::Point2> mean;           // host centre per future frame
  std::vector<std::array<double, 3>> cov;  // (σxx, σxy, σyy) m², network frame; empty = none
};

// The highlighted host of the frame and what is known about it.
struct RenderFocus {
  std::int64_t host_id = -1;
  std::vector<std::int64_t> neighbour_ids;      // its six-vehicle neighbourhood (without the host)
  std::vector<sim::Point2> observed_history;    // noisy observed centres of the host, oldest first
  std::vector<sim::Point2> neighbour_observed;  // last observed centres of the neighbours
  double predicted_at_s = -1.0;                 // time of the predictions shown; < 0 = none yet
  std::vector<RenderPrediction> predictions;    // one per model, same order as RenderFrame::models
  std::vector<sim::Point2> truth_future;        // ground truth after predicted_at_s, known so far
  // Closed loop (drive): the host is an ego, drawn in egoColour(); its
  // planned path (centres over the plan), and `predictions` hold the
  // neighbours' futures it acted on, one per neighbour.
  bool ego = false;
  std::vector<sim::Point2> planned_path;
};

struct ModelRmse {
  std::string model;
  double rmse_m = 0.0;  // running host RMSE over all horizons scored so far; NaN = none yet
};

struct RenderFrame {
  double time_s = 0.0;
  std::string scenario;
  std::string sensor;  // e.g. "ngsim-like x1"
  std::vector<RenderVehicle> vehicles;
  bool has_focus = false;
  RenderFocus focus;
  std::vector<std::string> models;  // legend order; each model keeps its colour
  std::vector<ModelRmse> rmse;
};

// kFixed: the study area straightened along the road, in strips; kFollow: a
// camera on the host; kMap: the road as it lies in SUMO's coordinates, curves
// as curves, everything mapped back through the road frame.
enum class RenderView { kFixed, kFollow, kMap };

struct RenderOptions {
  int width_px = 1280;
  int height_px = 720;
  double fps = 10.0;
  RenderView view = RenderView::kFixed;
  // Fixed view: the network x range shown (the study area by default).
  double view_start_m = 0.0;
  double view_end_m = 640.0;
  // Follow view: metres of road across the frame, camera centred on the focus.
  double follow_span_m = 120.0;
  // Map view: the network's road frame (road -> SUMO coordinates); the view
  // shows [view_start_m, view_end_m] of road as it lies, north up.
  std::shared_ptr<const sim::RoadFrame> road_frame;
  // Closed loop (drive): the legend names the ego and its planned path
  // instead of the host.
  bool closed_loop = false;
};

// A covariance (σxx, σxy, σyy) in the road frame at road point p, in SUMO's
// coordinates: rotated by the road's direction there (the map view's
// ellipses turn with the road).
std::array<double, 3> mapCovariance(const sim::RoadFrame& frame, const sim::Point2& p,
                                    const std::array<double, 3>& cov);

// Draws frames off-screen (no display is used). Colours are fixed per
// vehicle class and per model index so that a legend means the same in every
// frame.
class Renderer {
 public:
  Renderer(const sim::LaneGeometry& lanes, RenderOptions options);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // BGR pixels, height × width × 3, row-major.
  std::vector<std::uint8_t> render(const RenderFrame& frame);
  // Writes one frame as PNG (atomically); InputError on an unwritable path.
  void writePng(const RenderFrame& frame, const std::filesystem::path& path);

  const RenderOptions& options() const { return options_; }
  // Pixel of a network-frame point for the frame's camera (tests).
  std::array<int, 2> toPixel(const RenderFrame& frame, double x_m, double y_m) const;

  // Colours (BGR) used for the host, road surface and each class/model.
  static std::array<std::uint8_t, 3> hostColour();
  static std::array<std::uint8_t, 3> egoColour();
  static std::array<std::uint8_t, 3> roadColour();
  static std::array<std::uint8_t, 3> classColour(VehicleClass c, bool hov);
  static std::array<std::uint8_t, 3> modelColour(int index);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  RenderOptions options_;
};

// H.264 MP4 through OpenCV's FFmpeg backend (fourcc avc1); when that cannot
// be opened, MJPG in an AVI next to the requested path, and fallbackUsed()
// says so. Written to a temporary name and renamed on close(), so an
// interrupted run leaves no file that looks complete. InputError when the
// path cannot be written.
class VideoWriter {
 public:
  VideoWriter(const std::filesystem::path& path, double fps, int width_px, int height_px);
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  void write(const std::vector<std::uint8_t>& bgr);
  void close();
  const std::filesystem::path& path() const { return final_path_; }  // .mp4, or .avi on fallback
  bool fallbackUsed() const { return fallback_; }
  std::int64_t frames() const { return frames_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::filesystem::path final_path_;
  bool fallback_ = false;
  std::int64_t frames_ = 0;
};

}  // namespace iaknn::eval
