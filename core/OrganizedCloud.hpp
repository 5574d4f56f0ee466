#pragma once
/// Depth image -> organised point cloud with normals, in the camera frame.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <deque>
#include <memory>
#include <mutex>
#include <vector>

#include "core/CameraModel.hpp"
#include "core/PhotometricTexture.hpp"

namespace scanbench {

struct NormalOptions {
  int window_radius_px = 3;         ///< box window for smoothing points before differencing
  double max_depth_std_m = 0.01;    ///< windows with more depth spread straddle an edge: no normal
  /// RMS distance of the window's points from the plane of the pixel's normal: more means the
  /// window holds structure (a stone's edge, mixed pixels) beyond the sensor's noise: not planar.
  /// Such points are not rigidly attached to the scene (where a mixed pixel lands depends on the
  /// viewpoint), and registering them biases the along-track motion.
  double max_plane_residual_m = 0.0025;
  /// Where those windows straddle an edge, windows of this radius try again (0: never), kept
  /// where the pixel's own small window is planar. The normal then spans 4 e + 1 pixels, not
  /// 4 x window_radius_px + 1: a spike's head 2.5 cm across is 13 pixels at 0.8 m, and the full
  /// windows' normals cover little of it. Such normals are noisier and never planar; mapping
  /// takes them, registration does not. Off by default: the map gains about 60 % more points,
  /// at stone and tie edges mostly, and its deviation from the true surface grows (README,
  /// "Where to mount the cameras").
  int edge_radius_px = 0;
  /// Also OrganizedCloud::plane_points, which ours registers in place of the points when there.
  /// The depth noise lies along each ray; at a baseline it moves a point's projection in the
  /// other frame, and so which target pixel it meets, with its residual: each pair biased by
  /// the noise. The windows' plane carries little of it (README, "Each pair's bias").
  bool plane_points = false;
  /// The cloud laid out on the undistorted pinhole's grid (PinholeCamera::undistorted(); see
  /// UndistortedGrid): each grid pixel holds its nearest raw pixel's own point, its depth along
  /// its own ray. The windows the normals and the plane test take then cover the surface alike
  /// across the image, as they do through a lens without distortion; on the raw grid the lens
  /// stretches them differently from place to place, so two frames see a patch through
  /// differently shaped windows, which biases the pair (noise-free rail frames: docs/registration.md,
  /// "The lens's distortion and the windows"; with the sensor's noise it does not pay).
  /// Registration and mapping then project into cloudCamera(). Off by default.
  bool undistorted_grid = false;
  /// The points four pixels at a time (SSE2), and the window pass with AVX2 where the CPU has
  /// it, four bands of rows at a time: the same bits as the scalar passes, which `false` runs
  /// (tests compare the two).
  bool simd = true;
};

/// Points and normals laid out like the depth image (row-major, width x height). Invalid
/// pixels have `valid[i] == 0`; normals point towards the camera.
struct OrganizedCloud {
  int width = 0;
  int height = 0;
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;
  /// With NormalOptions::plane_points, at each planar pixel the point where its ray meets its
  /// own window's plane (the window's mean point, the pixel's normal): the point with the
  /// window's noise, 1/49 of the pixel's at the default radius (elsewhere zero). Empty without.
  std::vector<Eigen::Vector3f> plane_points;
  std::vector<unsigned char> valid;          ///< has a point
  std::vector<unsigned char> has_normal;     ///< has a point and a normal (the full windows')
  /// Has a point and a normal from NormalOptions::edge_radius_px's windows (near an edge).
  std::vector<unsigned char> edge_normal;
  /// Has a normal and its window is planar within NormalOptions::max_plane_residual_m: the
  /// points registration uses. (Mapping and change detection use every point with a normal,
  /// edge normals and small raised structures included.)
  std::vector<unsigned char> planar;
  cv::Mat bgr;                               ///< color registered to depth (may be empty)
  cv::Mat lamp_shading;                      ///< its lamps' shading (CameraCalibration; may be empty)

  int index(int u, int v) const { return v * width + u; }
  /// The color term's texture of `bgr` (empty without color), made on first use with those
  /// options' blur and high-pass radius (one texture per pair of them) and shared by copies of
  /// the cloud, so set `bgr` before the first call; thread-safe. By default registration asks
  /// for it only when the geometry leaves a direction unconstrained, so rail frames never pay.
  const Texture& texture(const PhotometricOptions& options) const;

 private:
  struct TextureCache {
    struct Entry {
      double blur_px;
      int highpass_radius_px;
      std::once_flag once;
      Texture texture;
    };
    std::mutex mutex;
    std::deque<Entry> entries;  // deque: an entry stays where it is as others are added
  };
  std::shared_ptr<TextureCache> texture_cache_ = std::make_shared<TextureCache>();
};

/// Back-projects a depth image (CV_32FC1 metres, 0 invalid) and estimates normals from
/// box-smoothed points (window sums slid along the image: O(1) per pixel) by central
/// differences.
OrganizedCloud makeOrganizedCloud(const cv::Mat& depth_m, const PinholeCamera& camera,
                                  const NormalOptions& options = {});
/// The camera a cloud made from `camera`'s images with these options is laid out on: `camera`,
/// or with NormalOptions::undistorted_grid its undistorted pinhole.
PinholeCamera cloudCamera(const PinholeCamera& camera, const NormalOptions& options);
/// An image of `camera`'s (any type, e.g. the color registered to depth) laid out as the cloud is
/// (NormalOptions::undistorted_grid: its raw pixels on the undistorted grid, zero where none;
/// otherwise the image itself). Empty stays empty.
cv::Mat toCloudGrid(const cv::Mat& image, const PinholeCamera& camera, const NormalOptions& options);

}  // namespace scanbench
