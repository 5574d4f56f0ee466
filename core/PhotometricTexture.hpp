#pragma once
/// The color term of registration: an illumination-invariant texture of the color registered
/// to depth, with its image gradients.
///
/// A down-looking camera over a road, or one looking along a straight rail, sees geometry
/// that does not constrain the motion along the track; the surface's texture does. The
/// enclosure's lamps move with the camera, so a surface point's brightness changes with where
/// it sits in the frame; the texture is therefore the log intensity less its local mean
/// (shading is a smooth factor on the albedo, and a factor is a sum in the log), as in dense
/// photometric odometry on high-passed images.
#include <opencv2/core.hpp>
#include <string>

namespace scanbench {

struct PhotometricOptions {
  /// Metres of point-to-plane residual one unit of texture (natural log of intensity) counts
  /// as: the geometric noise over the texture noise, so that both terms are in the same units
  /// (the Hessian's information stays per correspondence in (rad, m)). 0 switches the color
  /// term off.
  double weight_m = 0.0;
  /// Only once the geometry alone proves ill-conditioned (a road, a bare slab): from the next
  /// coarse-to-fine level on, or on the finest again if that is where. On rail frames, whose geometry is
  /// well-conditioned, the color term cut the per-pair error 2.5x but added a rotation bias over
  /// a metre (docs in the README's registration section).
  bool only_when_degenerate = true;
  /// Gaussian blur (pixels) of the texture before its gradients are taken.
  double blur_px = 1.0;
  /// Radius (pixels) of the local mean the texture is taken against (a square window). Near a
  /// hole in what the frame saw (a depth shadow, a pixel the color camera does not see) the
  /// mean is over the seen part of the window only, so it sits off the pixel, towards the seen
  /// side. Where the hole is on the ground and its edge shifts with the viewpoint (the ground a
  /// sleeper or a stone hides from an oblique ray), the color term is pulled towards standing
  /// still (holes fixed in the image were tried and do not pull; the mechanism is inferred from
  /// which pixels, left out, take the pull away). A small window leaves fewer pixels near a
  /// hole: at 2 (5 x 5) against 8 (17 x 17) rail pairs read their motion 27 instead of 48 um
  /// short at 5 cm and 39 instead of 55 at 35 cm, each pair's yaw spreads 25-38 % less, and the
  /// three 100 m rail surveys with color, less two other surveys' bias, come to 0.99, 2.76 and
  /// 4.37 mm (the 0.99 was 3.64 with 17 x 17; docs/registration.md, "The color term's window").
  int highpass_radius_px = 2;
  bool enabled() const { return weight_m > 0; }
  bool IsValid(std::string* error) const;
};

/// Texture: value (CV_32FC1, NaN where the color camera did not see the surface or the blur
/// window leaves what it saw) and its derivatives along u and v per pixel.
struct Texture {
  cv::Mat value, du, dv;
  bool empty() const { return value.empty(); }
};

/// Texture of `bgr` (CV_8UC3 registered to depth; black is unseen) where `valid` (CV_8UC1,
/// non-zero where depth has a point). Empty when the image carries no texture (a constant
/// fill, as a recording without color gets).
/// `shading` (CV_32FC1, bgr's size, may be empty) is taken off the log intensity first: the
/// lamps' part of it (LampShading).
Texture makeTexture(const cv::Mat& bgr, const cv::Mat& valid, const PhotometricOptions& options,
                    const cv::Mat& shading = cv::Mat());

/// The lamps' shading of one camera's color, from the frames of a run. The enclosure's lamps
/// move with the camera, so they light each pixel's view alike in every frame while the
/// surface under it changes: the mean log intensity per pixel over many frames is the lamps'
/// pattern (and the vignetting) with the surface's albedo averaged out. The high-pass takes off
/// its mean over the window but not its slope, bend and finer structure; what is left moves
/// with the camera and pulls the color term towards standing still: rail pairs through the
/// Kinect's lens turned by -26 urad at 5 cm, +26 at 35 cm (-29 and +50 with the 17 x 17 window
/// before; docs/registration.md, "The color term on rail, and the lamps' pattern").
class LampShading {
 public:
  /// Adds a frame's color registered to depth (CV_8UC3) where `valid` (CV_8UC1) has depth.
  void add(const cv::Mat& bgr, const cv::Mat& valid);
  int frames() const { return frames_; }
  /// The mean log intensity per pixel less its mean over the image (CV_32FC1; pixels seen in
  /// fewer than a tenth of the frames, or five, get none); empty without frames.
  cv::Mat estimate() const;

 private:
  cv::Mat sum_, count_;  // CV_64FC1
  int frames_ = 0;
};

}  // namespace scanbench
