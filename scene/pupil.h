// What a scene's telescope implies for the beam at the sensor: the pupil's
// amplitude on any grid of the relay frame. Used by the simulator (on its
// pupil grid) and the sensor (on the retrieval grid), so both see the same
// aperture; the samples that count as inside it are PupilMask
// (optics/aperture.h).
#pragma once

#include "optics/grid.h"
#include "scene/scene.h"

namespace nlcs {

// The telescope pupil as seen in the relay beam: a disk of `beam_diameter`
// (m) with the telescope's central obstruction and spiders scaled by
// d / D_tel. Anti-aliased: each sample holds the open fraction of its area,
// in [0, 1], on `grid` (relay frame, metres, centred on the optical axis).
// Throws InvalidArgument for a non-positive telescope diameter.
RealArray<double> TelescopePupil(const TelescopeConfig& telescope, double beam_diameter,
                                 const Grid& grid);

}  // namespace nlcs
