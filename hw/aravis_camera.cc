#include "hw/aravis_camera.h"

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/error.h"

#if NLCS_HAVE_ARAVIS
#include <arv.h>
#endif

namespace nlcs::hw {

#if !NLCS_HAVE_ARAVIS

bool AravisAvailable() { return false; }

std::unique_ptr<Camera> MakeAravisCamera(const Scene& /*scene*/) {
  throw InvalidArgument(
      "camera.driver = \"aravis\": this nlcs was built without Aravis; install libaravis-dev "
      "(tools/install-deps.sh) and rebuild, or use driver = \"simulated\"");
}

#else

bool AravisAvailable() { return true; }

namespace {

// GigE Vision 1.x block ids are 16 bits and skip 0 when they wrap.
constexpr std::uint64_t kBlockIdWrap = 65535;

// Bits per pixel each accepted format carries (Mono12 arrives in 16-bit words).
int FormatBits(const std::string& format) {
  if (format == "Mono8") return 8;
  if (format == "Mono12") return 12;
  if (format == "Mono16") return 16;
  return 0;
}

ArvPixelFormat FormatCode(const std::string& format) {
  if (format == "Mono8") return ARV_PIXEL_FORMAT_MONO_8;
  if (format == "Mono12") return ARV_PIXEL_FORMAT_MONO_12;
  return ARV_PIXEL_FORMAT_MONO_16;
}

// Takes a GError's message and frees it.
std::string Take(GError*& error) {
  std::string message = error != nullptr ? error->message : "unknown error";
  g_clear_error(&error);
  return message;
}

struct Found {
  std::string id, address, serial, model, vendor;
};

std::vector<Found> Discover() {
  arv_update_device_list();
  std::vector<Found> found;
  for (unsigned i = 0; i < arv_get_n_devices(); ++i) {
    auto text = [](const char* s) { return std::string(s != nullptr ? s : ""); };
    found.push_back({text(arv_get_device_id(i)), text(arv_get_device_address(i)),
                     text(arv_get_device_serial_nbr(i)), text(arv_get_device_model(i)),
                     text(arv_get_device_vendor(i))});
  }
  return found;
}

std::string List(const std::vector<Found>& found) {
  if (found.empty()) return "Aravis finds no camera";
  std::string out = "Aravis finds ";
  for (size_t i = 0; i < found.size(); ++i) {
    out += Concat(i > 0 ? ", " : "", "\"", found[i].id, "\"",
                  found[i].address.empty() ? "" : Concat(" at ", found[i].address));
  }
  return out;
}

class AravisCamera : public Camera {
 public:
  explicit AravisCamera(const Scene& scene)
      : config_(scene.camera),
        detector_(scene.detector),
        bits_(FormatBits(config_.pixel_format)),
        exposure_(config_.exposure.value_or(detector_.exposure)) {
    NLCS_CHECK(bits_ > 0, "pixel format ", config_.pixel_format, " passed the scene's schema");
    if (bits_ < detector_.bit_depth) {
      throw InvalidArgument(Concat("camera.pixel_format = \"", config_.pixel_format, "\" holds ",
                                   bits_, " bits, detector.bit_depth = ", detector_.bit_depth,
                                   ": choose a wider format or lower detector.bit_depth"));
    }
    std::string why;
    if (!Connect(&why, true)) {
      throw HardwareError(Concat("camera.device = \"", config_.device, "\": ", why,
                                 "; check the camera's power and network, or name it in "
                                 "camera.device (arv-tool-0.8 lists them)"));
    }
  }

  ~AravisCamera() override { Disconnect(true); }

  std::string Describe() const override { return description_; }
  int sensor_nx() const override { return detector_.nx; }
  int sensor_ny() const override { return detector_.ny; }
  double pixel_pitch() const override { return detector_.pixel_pitch; }
  double bias_adu() const override { return detector_.bias; }
  double max_adu() const override { return std::ldexp(1.0, bits_) - 1.0; }
  CameraSettings settings() const override {
    CameraSettings s;
    s.exposure = exposure_;
    s.gain = detector_.gain;
    return s;
  }

  void Configure(const CameraSettings& settings) override {
    settings.Validate(sensor_nx(), sensor_ny());
    if (settings.window.width != 0) {
      throw InvalidArgument(
          "camera.window: a real camera reads the scene's window; set "
          "camera.offset_x, camera.offset_y and detector.size instead");
    }
    if (settings.gain != detector_.gain) {
      throw InvalidArgument(Concat("camera.gain = ", settings.gain,
                                   " e/ADU: the conversion gain of a real camera is "
                                   "detector.gain; set the camera's own gain with camera.gain"));
    }
    exposure_ = settings.exposure;
    if (camera_ != nullptr) SetExposure(true);
  }

  Frame Acquire(double timeout) override {
    std::string why;
    if (camera_ == nullptr && !Connect(&why, false)) {
      throw DeviceFault("lost", Concat(description_, ": ", why, "; the next attempt looks again"));
    }
    GError* error = nullptr;
    // Frames that arrived since the last call began before it: hand them back.
    while (ArvBuffer* old = arv_stream_try_pop_buffer(stream_))
      arv_stream_push_buffer(stream_, old);
    int wanted = 1;
    if (software_trigger_) {
      arv_camera_software_trigger(camera_, &error);
      if (error != nullptr) Lost(Concat("no answer to the software trigger (", Take(error), ")"));
    } else {
      wanted = 2;  // free running: the first frame may have begun before this call
    }
    ArvBuffer* buffer = nullptr;
    for (int k = 0; k < wanted; ++k) {
      if (buffer != nullptr) arv_stream_push_buffer(stream_, buffer);
      buffer = arv_stream_timeout_pop_buffer(stream_, static_cast<guint64>(timeout * 1e6));
      if (buffer == nullptr) {
        // Silence: is the camera still there?
        arv_camera_get_payload(camera_, &error);
        if (error != nullptr) Lost(Concat("no frame and no answer (", Take(error), ")"));
        throw DeviceFault("timeout", Concat(description_, ": no frame within ", timeout, " s"));
      }
    }
    const ArvBufferStatus status = arv_buffer_get_status(buffer);
    const std::uint64_t id = arv_buffer_get_frame_id(buffer);
    if (status != ARV_BUFFER_STATUS_SUCCESS) {
      arv_stream_push_buffer(stream_, buffer);
      const std::uint64_t sequence = Advance(id);
      // An incomplete frame (Aravis gave up on its missing packets) is one lost on the way too.
      if (status == ARV_BUFFER_STATUS_MISSING_PACKETS || status == ARV_BUFFER_STATUS_TIMEOUT) {
        throw DeviceFault("dropped",
                          Concat(description_, ": frame ", id, " arrived with packets ",
                                 status == ARV_BUFFER_STATUS_TIMEOUT ? "still missing" : "missing",
                                 " (check the link, jumbo frames and the host's "
                                 "receive buffers)"),
                          sequence);
      }
      throw DeviceFault("corrupted",
                        Concat(description_, ": frame ", id, " failed (Aravis buffer status ",
                               static_cast<int>(status), ")"),
                        sequence);
    }
    Frame frame;
    frame.width = arv_buffer_get_image_width(buffer);
    frame.height = arv_buffer_get_image_height(buffer);
    const ArvPixelFormat format = arv_buffer_get_image_pixel_format(buffer);
    size_t bytes = 0;
    const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_data(buffer, &bytes));
    const size_t pixels = static_cast<size_t>(frame.width) * frame.height;
    const size_t depth = bits_ > 8 ? 2 : 1;
    if (format != FormatCode(config_.pixel_format) || data == nullptr || bytes < pixels * depth) {
      arv_stream_push_buffer(stream_, buffer);
      const std::uint64_t sequence = Advance(id);
      throw DeviceFault("corrupted",
                        Concat(description_, ": frame ", id, " is ", frame.width, "x", frame.height,
                               " in format 0x", std::hex, static_cast<unsigned>(format), std::dec,
                               " (", bytes, " bytes), expected ", config_.pixel_format),
                        sequence);
    }
    frame.adu.resize(pixels);
    if (depth == 1) {
      for (size_t i = 0; i < pixels; ++i) frame.adu[i] = static_cast<float>(data[i]);
    } else {
      // GenICam Mono12 / Mono16: little-endian 16-bit words.
      for (size_t i = 0; i < pixels; ++i) {
        frame.adu[i] = static_cast<float>(static_cast<unsigned>(data[2 * i]) |
                                          (static_cast<unsigned>(data[2 * i + 1]) << 8));
      }
    }
    arv_stream_push_buffer(stream_, buffer);
    frame.sequence = Advance(id);
    return frame;
  }

 private:
  // Opens the camera and applies every setting. Returns false with `why` if
  // it cannot be found or opened; throws InvalidArgument for a setting it refuses.
  bool Connect(std::string* why, bool first) {
    const std::vector<Found> found = Discover();
    const Found* match = nullptr;
    for (const Found& f : found) {
      if (config_.device.empty() || f.id == config_.device || f.serial == config_.device ||
          f.address == config_.device) {
        if (match != nullptr && config_.device.empty()) {
          *why = Concat("more than one camera (", List(found), "); name one in camera.device");
          return false;
        }
        if (match == nullptr) match = &f;
      }
    }
    // A camera on another subnet is not discovered but may answer at its address.
    const std::string address = match != nullptr ? match->address : config_.device;
    if (address.empty()) {
      *why = Concat("not found (", List(found), ")");
      return false;
    }
    // Opened at its address: opened by id, Aravis 0.8.26 streamed no frame
    // from its GigE Vision simulator on the loopback interface.
    GError* error = nullptr;
    camera_ = arv_camera_new(address.c_str(), &error);
    if (camera_ == nullptr) {
      *why = Concat(match != nullptr ? "found but not opened" : "not found", " (", Take(error),
                    match != nullptr ? "" : Concat("; ", List(found)), ")");
      return false;
    }
    try {
      Apply(first);
    } catch (const DeviceFault& fault) {
      Disconnect(false);
      *why = fault.what();
      return false;
    } catch (...) {
      Disconnect(false);
      throw;
    }
    last_id_.reset();  // the camera's counter may have restarted
    return true;
  }

  // A GError from a call that configures the camera.
  void Check(GError*& error, const std::string& what) {
    if (error == nullptr) return;
    const bool gone = error->domain == ARV_DEVICE_ERROR;
    const std::string message = Take(error);
    if (gone) throw DeviceFault("lost", Concat(what, ": ", message));
    throw InvalidArgument(Concat(what, ": the camera refuses it (", message, ")"));
  }

  void Apply(bool first) {
    GError* error = nullptr;
    int sensor_w = 0, sensor_h = 0;
    arv_camera_get_sensor_size(camera_, &sensor_w, &sensor_h, &error);
    Check(error, "reading the sensor size");
    if (config_.offset_x + detector_.nx > sensor_w || config_.offset_y + detector_.ny > sensor_h) {
      throw InvalidArgument(Concat("camera.offset = (", config_.offset_x, ", ", config_.offset_y,
                                   ") with detector.size = [", detector_.nx, ", ", detector_.ny,
                                   "] leaves the camera's ", sensor_w, "x", sensor_h,
                                   " sensor: move the window or shrink detector.size"));
    }
    guint n = 0;
    const char** formats = arv_camera_dup_available_pixel_formats_as_strings(camera_, &n, &error);
    Check(error, "reading the pixel formats");
    bool offered = false;
    std::string offers;
    for (guint i = 0; i < n; ++i) {
      offered = offered || config_.pixel_format == formats[i];
      offers += Concat(i > 0 ? ", " : "", formats[i]);
    }
    g_free(formats);
    if (!offered) {
      throw InvalidArgument(Concat("camera.pixel_format = \"", config_.pixel_format,
                                   "\": the camera offers ", offers));
    }
    arv_camera_set_pixel_format_from_string(camera_, config_.pixel_format.c_str(), &error);
    Check(error, Concat("camera.pixel_format = \"", config_.pixel_format, "\""));
    // The offsets after the size shrinks, so that the window always fits.
    arv_camera_set_region(camera_, 0, 0, detector_.nx, detector_.ny, &error);
    Check(error, Concat("detector.size = [", detector_.nx, ", ", detector_.ny, "]"));
    arv_camera_set_region(camera_, config_.offset_x, config_.offset_y, detector_.nx, detector_.ny,
                          &error);
    Check(error, Concat("camera.offset = (", config_.offset_x, ", ", config_.offset_y, ")"));
    int x = 0, y = 0, w = 0, h = 0;
    arv_camera_get_region(camera_, &x, &y, &w, &h, &error);
    Check(error, "reading the window");
    if (x != config_.offset_x || y != config_.offset_y || w != detector_.nx || h != detector_.ny) {
      throw InvalidArgument(Concat("camera window ", w, "x", h, " at (", x, ", ", y,
                                   ") instead of ", detector_.nx, "x", detector_.ny, " at (",
                                   config_.offset_x, ", ", config_.offset_y,
                                   "): the camera rounds it; choose sizes and "
                                   "offsets it accepts (e.g. multiples of 16)"));
    }
    SetExposure(first);
    if (config_.gain) {
      double lo = 0, hi = 0;
      arv_camera_get_gain_bounds(camera_, &lo, &hi, &error);
      Check(error, "reading the gain bounds");
      if (*config_.gain < lo || *config_.gain > hi) {
        throw InvalidArgument(
            Concat("camera.gain = ", *config_.gain, ": the camera allows [", lo, ", ", hi, "]"));
      }
      arv_camera_set_gain(camera_, *config_.gain, &error);
      Check(error, Concat("camera.gain = ", *config_.gain));
    }
    arv_camera_set_acquisition_mode(camera_, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
    Check(error, "continuous acquisition");
    software_trigger_ = arv_camera_is_software_trigger_supported(camera_, &error);
    Check(error, "reading the trigger sources");
    if (software_trigger_) {
      arv_camera_set_trigger(camera_, "Software", &error);
      Check(error, "the software trigger");
    }
    const guint payload = arv_camera_get_payload(camera_, &error);
    Check(error, "reading the frame size");
    stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, &error);
    if (stream_ == nullptr) throw DeviceFault("lost", Concat("no stream: ", Take(error)));
    for (int i = 0; i < 4; ++i) arv_stream_push_buffer(stream_, arv_buffer_new(payload, nullptr));
    arv_camera_start_acquisition(camera_, &error);
    Check(error, "starting the acquisition");
    if (first) {
      const char* vendor = arv_camera_get_vendor_name(camera_, &error);
      Check(error, "reading the vendor");
      const char* model = arv_camera_get_model_name(camera_, &error);
      Check(error, "reading the model");
      const char* serial = arv_camera_get_device_serial_number(camera_, &error);
      g_clear_error(&error);  // optional in GenICam
      description_ = Concat("Aravis camera ", vendor != nullptr ? vendor : "?", " ",
                            model != nullptr ? model : "?",
                            serial != nullptr ? Concat(" ", serial) : std::string(), " (",
                            detector_.nx, "x", detector_.ny, " at (", config_.offset_x, ", ",
                            config_.offset_y, "), ", config_.pixel_format, ")");
    }
  }

  void SetExposure(bool first) {
    GError* error = nullptr;
    const bool available = arv_camera_is_exposure_time_available(camera_, &error);
    Check(error, "reading the exposure");
    if (!available) {
      if (first && config_.exposure) {
        throw InvalidArgument(
            "camera.exposure: the camera has no exposure time to set; drop the key");
      }
      return;
    }
    double lo = 0, hi = 0;  // µs
    arv_camera_get_exposure_time_bounds(camera_, &lo, &hi, &error);
    Check(error, "reading the exposure bounds");
    const double us = exposure_ * 1e6;
    if (us < lo || us > hi) {
      throw InvalidArgument(Concat("camera.exposure = ", exposure_, " s: the camera allows [",
                                   lo * 1e-6, ", ", hi * 1e-6, "] s"));
    }
    arv_camera_set_exposure_time(camera_, us, &error);
    Check(error, Concat("camera.exposure = ", exposure_, " s"));
  }

  // Closes a camera that stopped answering and reports it.
  [[noreturn]] void Lost(const std::string& what) {
    Disconnect(false);
    throw DeviceFault("lost",
                      Concat(description_, ": ", what, "; the next attempt looks for it again"));
  }

  void Disconnect(bool stop) {
    if (camera_ != nullptr && stop && stream_ != nullptr) {
      GError* error = nullptr;
      arv_camera_stop_acquisition(camera_, &error);
      g_clear_error(&error);  // closing anyway
    }
    if (stream_ != nullptr) g_object_unref(stream_);
    if (camera_ != nullptr) g_object_unref(camera_);
    stream_ = nullptr;
    camera_ = nullptr;
  }

  // The sequence number of the frame with block id `id`: the previous one
  // plus the ids between (across the 16-bit wrap); 1 more after a reconnection.
  std::uint64_t Advance(std::uint64_t id) {
    std::uint64_t step = 1;
    if (last_id_) {
      if (id > *last_id_) {
        step = id - *last_id_;
      } else if (*last_id_ <= kBlockIdWrap && *last_id_ - id > kBlockIdWrap / 2) {
        step = id + kBlockIdWrap - *last_id_;
      }
    }
    last_id_ = id;
    sequence_ += step;
    return sequence_;
  }

  const CameraConfig config_;
  const DetectorConfig detector_;
  const int bits_;
  double exposure_;  // s
  std::string description_ = "Aravis camera";
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  bool software_trigger_ = false;
  std::optional<std::uint64_t> last_id_;
  std::uint64_t sequence_ = 0;
};

}  // namespace

std::unique_ptr<Camera> MakeAravisCamera(const Scene& scene) {
  NLCS_CHECK(scene.camera.driver == "aravis", "an Aravis camera for driver ", scene.camera.driver);
  return std::make_unique<AravisCamera>(scene);
}

#endif

}  // namespace nlcs::hw
