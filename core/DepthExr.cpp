#include "core/DepthExr.hpp"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfStdIO.h>
#include <half.h>

#include <filesystem>

#include "core/Error.hpp"

namespace scanbench {

std::vector<char> encodeDepthExr(const Frame& frame) {
  const cv::Mat& z = frame.depth_m;
  CV_Assert(z.type() == CV_32FC1 && z.isContinuous());
  const int W = z.cols, H = z.rows;
  Imf::Header header(W, H);
  header.compression() = Imf::ZIP_COMPRESSION;
  Imf::FrameBuffer fb;
  const auto add = [&](const char* name, Imf::PixelType type, const cv::Mat& m, std::size_t bytes) {
    CV_Assert(m.isContinuous() && m.cols == W && m.rows == H);
    header.channels().insert(name, Imf::Channel(type));
    fb.insert(name, Imf::Slice(type, const_cast<char*>(reinterpret_cast<const char*>(m.data)), bytes, bytes * W));
  };
  add("Z", Imf::FLOAT, z, sizeof(float));
  cv::Mat valid(H, W, CV_16UC1);
  for (int i = 0; i < W * H; ++i)
    valid.at<std::uint16_t>(i) = half(z.at<float>(i) > 0 ? 1.0f : 0.0f).bits();
  add("valid", Imf::HALF, valid, sizeof(std::uint16_t));
  cv::Mat material, defect;
  if (!frame.depth_true_m.empty()) add("Z_true", Imf::FLOAT, frame.depth_true_m, sizeof(float));
  if (!frame.amplitude.empty()) add("amplitude", Imf::FLOAT, frame.amplitude, sizeof(float));
  if (!frame.material.empty()) {
    frame.material.convertTo(material, CV_32S);  // UINT channel: 32-bit
    add("material", Imf::UINT, material, sizeof(std::uint32_t));
  }
  if (!frame.defect.empty()) {
    frame.defect.convertTo(defect, CV_32S);
    add("defect", Imf::UINT, defect, sizeof(std::uint32_t));
  }
  Imf::StdOSStream stream;
  {
    Imf::OutputFile file(stream, header);
    file.setFrameBuffer(fb);
    file.writePixels(H);
  }
  const std::string s = stream.str();
  return std::vector<char>(s.begin(), s.end());
}

cv::Mat readDepthExrChannel(const std::string& path, const std::string& channel) {
  if (!std::filesystem::exists(path)) throw InputError(path + ": missing depth image");
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int W = dw.max.x - dw.min.x + 1, H = dw.max.y - dw.min.y + 1;
    if (!file.header().channels().findChannel(channel))
      throw InputError(path + ": EXR has no '" + channel + "' channel");
    const bool material = channel == "material" || channel == "defect";
    cv::Mat out(H, W, material ? CV_32S : CV_32FC1);
    const std::size_t bytes = 4;
    char* base = reinterpret_cast<char*>(out.data) - (std::ptrdiff_t(dw.min.x) + std::ptrdiff_t(dw.min.y) * W) * bytes;
    Imf::FrameBuffer fb;
    fb.insert(channel, Imf::Slice(material ? Imf::UINT : Imf::FLOAT, base, bytes, bytes * W));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    if (material) out.convertTo(out, CV_16UC1);
    return out;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(path + ": corrupt EXR depth image (" + e.what() + ")");
  }
}

cv::Mat readDepthExr(const std::string& path) { return readDepthExrChannel(path, "Z"); }

}  // namespace scanbench
