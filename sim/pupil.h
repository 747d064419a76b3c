// The simulator's pupil grid. The pupil's amplitude on it is
// TelescopePupil (scene/pupil.h), the same function the sensor uses on the
// retrieval grid.
#pragma once

#include "optics/grid.h"

namespace nlcs {

// The relay-frame pupil grid used by the simulator: `samples` across, pitch
// chosen so the beam diameter spans samples - 4 (room for the soft edge).
Grid PupilGrid(double beam_diameter, int samples);

}  // namespace nlcs
