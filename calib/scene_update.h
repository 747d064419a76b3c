// Writing a calibrated scene back as the user's own file: only the fitted
// values change, every other line (and its comments) stays as written.
#pragma once

#include <map>
#include <string>

#include "scene/scene.h"

namespace nlcs {

// Returns `original` (the text of the scene's top-level file) with the
// calibrated values of `calibrated` written into it:
//  * lens.focal_length replaced in place where the file sets it (else added
//    to its [lens] table, or a new one);
//  * [calibration] and [dm.registration] replaced by fresh tables at the end;
//  * detector.roi (the ROIs the shifts were measured in) replaced in place,
//    or added to [detector].
// Each value named in `sigmas` (FitParameter names: "focal_length",
// "z_offset[2]", "shift_x[1]", "rotation[3]", "pixel_scale[1]", "flux[4]",
// "dm.shift_x", "dm.rotation", "dm.magnification", ...) carries its 1-sigma
// uncertainty as a comment on its line; a list entry without one is "held".
// The result is parsed back (includes resolved from `base_dir`) and checked
// to give the calibrated values; throws Error if it does not (a bug, never
// a file written wrong), SceneError if `original` does not parse.
std::string UpdateSceneText(const std::string& original, const std::string& origin,
                            const std::string& base_dir, const Scene& calibrated,
                            const std::string& header_comment,
                            const std::map<std::string, double>& sigmas = {});

}  // namespace nlcs
