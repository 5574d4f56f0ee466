#include "capture/Freenect2Recorder.hpp"

#include "core/Error.hpp"

#ifdef SCANBENCH_HAVE_FREENECT2
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <libfreenect2/frame_listener_impl.h>
#include <libfreenect2/libfreenect2.hpp>
#include <libfreenect2/logger.h>
#include <libfreenect2/packet_pipeline.h>
#include <libfreenect2/registration.h>
#include <memory>
#include <opencv2/imgproc.hpp>

#include "core/TumDataset.hpp"
#endif

namespace scanbench {

#ifndef SCANBENCH_HAVE_FREENECT2

bool haveFreenect2() { return false; }

std::size_t recordFreenect2(const RecordOptions&) {
  throw InputError("record: this scanbench was built without libfreenect2 (not a Debian 12 package); build "
                   "libfreenect2 from source and configure with -DSCANBENCH_WITH_FREENECT2=ON (README, Real capture)");
}

#else

namespace {

std::atomic<bool> g_stop{false};
extern "C" void onSigint(int) { g_stop = true; }

libfreenect2::PacketPipeline* makePipeline(const std::string& name) {
  if (name == "cpu") return new libfreenect2::CpuPacketPipeline();
#ifdef LIBFREENECT2_WITH_OPENGL_SUPPORT
  if (name == "opengl") return new libfreenect2::OpenGLPacketPipeline();
#endif
#ifdef LIBFREENECT2_WITH_OPENCL_SUPPORT
  if (name == "opencl") return new libfreenect2::OpenCLPacketPipeline();
#endif
#ifdef LIBFREENECT2_WITH_CUDA_SUPPORT
  if (name == "cuda") return new libfreenect2::CudaPacketPipeline();
#endif
  throw InputError("record: --pipeline '" + name + "' is not in this libfreenect2 build (cpu always is)");
}

}  // namespace

bool haveFreenect2() { return true; }

std::size_t recordFreenect2(const RecordOptions& o) {
  namespace fs = std::filesystem;
  if (!(o.fps > 0 && o.fps <= 30)) throw InputError("record: --fps must be in (0, 30]");
  libfreenect2::setGlobalLogger(libfreenect2::createConsoleLogger(libfreenect2::Logger::Warning));
  libfreenect2::Freenect2 context;
  if (context.enumerateDevices() == 0) throw InputError("record: no Kinect v2 found (libfreenect2 enumerated none)");
  const std::string serial = o.serial.empty() ? context.getDefaultDeviceSerialNumber() : o.serial;
  libfreenect2::Freenect2Device* device = context.openDevice(serial, makePipeline(o.pipeline));
  if (!device) throw InputError("record: cannot open the Kinect v2 '" + serial + "'");
  libfreenect2::SyncMultiFrameListener listener(libfreenect2::Frame::Color | libfreenect2::Frame::Depth);
  device->setColorFrameListener(&listener);
  device->setIrAndDepthFrameListener(&listener);
  if (!device->start()) {
    device->close();
    throw InputError("record: the Kinect v2 '" + serial + "' does not start streaming");
  }
  const libfreenect2::Freenect2Device::IrCameraParams ir = device->getIrCameraParams();
  const libfreenect2::Freenect2Device::ColorCameraParams color = device->getColorCameraParams();
  libfreenect2::Registration registration(ir, color);
  libfreenect2::Frame undistorted(512, 424, 4), registered(512, 424, 4);

  RigCalibration rig;
  rig.depth_scale = o.depth_scale;
  rig.cameras.resize(1);
  PinholeCamera& k = rig.cameras[0].intrinsics;
  k.width = 512, k.height = 424;
  k.fx = ir.fx, k.fy = ir.fy, k.cx = ir.cx, k.cy = ir.cy;
  k.k1 = k.k2 = k.k3 = k.p1 = k.p2 = 0;  // Registration undistorts the depth
  const std::string staging = o.out + ".partial";
  fs::remove_all(staging);
  std::size_t frames = 0;
  {
    TumDatasetWriter writer(staging, rig);
    g_stop = false;
    const auto previous = std::signal(SIGINT, onSigint);
    const auto t0 = std::chrono::steady_clock::now();
    double next_t = 0;
    while (!g_stop) {
      libfreenect2::FrameMap map;
      if (!listener.waitForNewFrame(map, 10 * 1000)) {
        std::signal(SIGINT, previous);
        device->stop();
        device->close();
        throw InputError("record: no frame from the Kinect v2 in 10 s");
      }
      const double t = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (elapsed + 1e-3 >= next_t) {
        next_t = elapsed + 1.0 / o.fps;
        registration.apply(map[libfreenect2::Frame::Color], map[libfreenect2::Frame::Depth], &undistorted, &registered);
        Frame f;
        f.t = t;
        f.camera = 0;
        // Undistorted depth in mm (float, 0 = invalid) to metres; registered color is BGRX.
        cv::Mat(424, 512, CV_32FC1, undistorted.data).convertTo(f.depth_m, CV_32F, 1e-3);
        cv::cvtColor(cv::Mat(424, 512, CV_8UC4, registered.data), f.bgr, cv::COLOR_BGRA2BGR);
        RigFrame r;
        r.index = int(frames);
        r.frames.push_back(std::move(f));
        writer.write(r);
        ++frames;
        std::fprintf(stderr, "\rrecord %zu frames, %.1f s", frames, elapsed);
      }
      listener.release(map);
      if ((o.max_frames && frames >= o.max_frames) || (o.max_seconds > 0 && elapsed >= o.max_seconds)) break;
    }
    std::fprintf(stderr, "\n");
    std::signal(SIGINT, previous);
    device->stop();
    writer.finish();
  }
  {
    std::ofstream info(staging + "/device.json");
    info << "{\"serial\": \"" << device->getSerialNumber() << "\", \"firmware\": \"" << device->getFirmwareVersion()
         << "\", \"pipeline\": \"" << o.pipeline << "\",\n \"ir\": {\"fx\": " << ir.fx << ", \"fy\": " << ir.fy
         << ", \"cx\": " << ir.cx << ", \"cy\": " << ir.cy << ", \"k1\": " << ir.k1 << ", \"k2\": " << ir.k2
         << ", \"k3\": " << ir.k3 << ", \"p1\": " << ir.p1 << ", \"p2\": " << ir.p2 << "},\n \"color\": {\"fx\": "
         << color.fx << ", \"fy\": " << color.fy << ", \"cx\": " << color.cx << ", \"cy\": " << color.cy
         << "},\n \"stamps\": \"host clock at arrival, seconds since the epoch\"}\n";
  }
  device->close();
  if (frames == 0) {
    fs::remove_all(staging);
    throw InputError("record: stopped before the first frame");
  }
  fs::remove_all(o.out);
  fs::rename(staging, o.out);
  return frames;
}

#endif

}  // namespace scanbench
