// A GenICam / GigE Vision (or USB3 Vision) camera through Aravis 0.8, as an
// hw::Camera: the scene's [camera] block (driver = "aravis") names it and
// sets its pixel format, exposure, gain and window; the window is the
// scene's detector (detector.size pixels at camera.offset_x, offset_y).
//
// Frames are taken on a software trigger when the camera offers one (each
// Acquire triggers one exposure after the DM has settled); otherwise the
// camera runs free and Acquire discards the first frame it receives, which
// may have begun before the call. Faults, each a DeviceFault the sequencer
// records in the poke journal and retries:
//   timeout   no frame within the time-out, the camera still answering
//   dropped   a frame arrived with packets missing (ARV_BUFFER_STATUS_MISSING_PACKETS,
//             or _TIMEOUT: the stream gave up waiting for them)
//   corrupted a frame of another size or pixel format than set
//   lost      the camera stopped answering; it is closed, and the next attempt
//             finds and opens it again (settings reapplied)
// The frame counter (Frame::sequence) follows the camera's block ids, so a
// frame the camera sent but the host never received shows as a jump; after a
// reconnection it continues from the last frame seen.
//
// Built without Aravis (pkg-config aravis-0.8 not found), MakeAravisCamera
// refuses with one line saying how to get it.
#pragma once

#include <memory>

#include "hw/device.h"
#include "scene/scene.h"

namespace nlcs::hw {

// Whether this nlcs was built with Aravis.
bool AravisAvailable();

// Opens scene.camera's device. Throws InvalidArgument for a setting the
// camera cannot take (a pixel format it lacks or too narrow for
// detector.bit_depth, a window off its sensor, an exposure or gain beyond
// its bounds), HardwareError if the camera cannot be found or opened (one
// line listing the cameras Aravis sees).
std::unique_ptr<Camera> MakeAravisCamera(const Scene& scene);

}  // namespace nlcs::hw
