#include "core/PhotometricTexture.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <limits>

namespace scanbench {

bool PhotometricOptions::IsValid(std::string* error) const {
  if (!(weight_m >= 0) || !std::isfinite(weight_m)) {
    if (error) *error = "photometric weight must be finite and >= 0";
    return false;
  }
  if (!(blur_px > 0) || blur_px > 20) {
    if (error) *error = "photometric blur must be in (0, 20] pixels";
    return false;
  }
  if (highpass_radius_px < 1) {
    if (error) *error = "photometric high-pass radius must be >= 1 pixel";
    return false;
  }
  return true;
}

namespace {

/// Natural log of (k + 0.5) / 255 for 8-bit levels k.
const cv::Mat& logTable() {
  static const cv::Mat table = [] {
    cv::Mat t(1, 256, CV_32F);
    for (int k = 0; k < 256; ++k) t.at<float>(k) = std::log((k + 0.5f) / 255.0f);
    return t;
  }();
  return table;
}

/// A color image's gray levels, where they were seen (non-black, and `valid`: CV_8UC1, non-zero
/// where depth has a point), and their log intensity by table.
struct LogIntensity {
  cv::Mat gray, seen, logi;
};
LogIntensity logIntensity(const cv::Mat& bgr, const cv::Mat& valid) {
  CV_Assert(bgr.type() == CV_8UC3 && valid.type() == CV_8UC1 && bgr.size() == valid.size());
  LogIntensity l;
  cv::cvtColor(bgr, l.gray, cv::COLOR_BGR2GRAY);
  l.seen = (l.gray > 0) & (valid != 0);
  cv::LUT(l.gray, logTable(), l.logi);
  return l;
}

}  // namespace

void LampShading::add(const cv::Mat& bgr, const cv::Mat& valid) {
  const LogIntensity l = logIntensity(bgr, valid);
  if (sum_.empty()) {
    sum_ = cv::Mat::zeros(bgr.size(), CV_64F);
    count_ = cv::Mat::zeros(bgr.size(), CV_64F);
  }
  CV_Assert(bgr.size() == sum_.size());
  cv::add(sum_, l.logi, sum_, l.seen, CV_64F);
  cv::add(count_, cv::Scalar(1.0), count_, l.seen, CV_64F);
  ++frames_;
}

cv::Mat LampShading::estimate() const {
  if (frames_ == 0) return {};
  // Pixels seen in too few frames to average their surface out take the overall mean.
  const cv::Mat seen = count_ >= std::max(5.0, 0.1 * frames_);
  cv::Mat mean = sum_ / cv::max(count_, 1.0);
  const double overall = cv::mean(mean, seen)[0];
  mean.setTo(overall, ~seen);
  cv::Mat out;
  cv::subtract(mean, cv::Scalar(overall), out);
  out.convertTo(out, CV_32F);
  return out;
}

Texture makeTexture(const cv::Mat& bgr, const cv::Mat& valid, const PhotometricOptions& options,
                    const cv::Mat& shading) {
  if (bgr.empty() || !options.enabled()) return {};
  LogIntensity l = logIntensity(bgr, valid);
  const cv::Mat& seen = l.seen;
  double lo = 0, hi = 0;
  cv::minMaxLoc(l.gray, &lo, &hi, nullptr, nullptr, seen);
  if (!(hi > lo)) return {};  // no texture: a constant fill or nothing seen

  // Log intensity less the lamps' shading, zero where unseen.
  cv::Mat mask;
  cv::Mat& logi = l.logi;
  seen.convertTo(mask, CV_32F, 1.0 / 255);
  if (!shading.empty()) {
    CV_Assert(shading.type() == CV_32FC1 && shading.size() == bgr.size());
    logi -= shading;
  }
  logi = logi.mul(mask);
  // High-pass: the log intensity less its mean over the seen pixels of the window.
  const int r = options.highpass_radius_px;
  const cv::Size box(2 * r + 1, 2 * r + 1);
  cv::Mat sum, count;
  cv::boxFilter(logi, sum, CV_32F, box, cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  cv::boxFilter(mask, count, CV_32F, box, cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  cv::Mat high = logi - sum / cv::max(count, 1.0f);
  high = high.mul(mask);
  // Blur, then keep pixels whose blur window (and the gradient's neighbours) was all seen and
  // whose mean window was mostly seen.
  const int k = 2 * static_cast<int>(std::ceil(3 * options.blur_px)) + 1;
  cv::Mat blurred, inside;
  cv::GaussianBlur(high, blurred, cv::Size(k, k), options.blur_px, options.blur_px, cv::BORDER_CONSTANT);
  cv::erode(seen, inside, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k + 2, k + 2)), cv::Point(-1, -1), 1,
            cv::BORDER_CONSTANT, 0);
  const float min_count = 0.5f * box.area();

  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  const int h = bgr.rows, w = bgr.cols;
  Texture t;
  t.value.create(h, w, CV_32F);
  t.du.create(h, w, CV_32F);
  t.dv.create(h, w, CV_32F);
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
    for (int v = rows.begin(); v != rows.end(); ++v) {
      float* val = t.value.ptr<float>(v);
      float* du = t.du.ptr<float>(v);
      float* dv = t.dv.ptr<float>(v);
      const float* b = blurred.ptr<float>(v);
      const std::uint8_t* in = inside.ptr<std::uint8_t>(v);
      const float* c = count.ptr<float>(v);
      for (int u = 0; u < w; ++u) {
        if (!in[u] || c[u] < min_count || u < 1 || v < 1 || u + 1 >= w || v + 1 >= h) {
          val[u] = du[u] = dv[u] = kNaN;
          continue;
        }
        val[u] = b[u];
        du[u] = 0.5f * (b[u + 1] - b[u - 1]);
        dv[u] = 0.5f * (blurred.ptr<float>(v + 1)[u] - blurred.ptr<float>(v - 1)[u]);
      }
    }
  });
  return t;
}

}  // namespace scanbench
