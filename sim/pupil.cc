#include "sim/pupil.h"

#include "core/error.h"

namespace nlcs {

Grid PupilGrid(double beam_diameter, int samples) {
  RequirePositive(beam_diameter, "relay.beam_diameter (m)");
  if (samples < 16) throw InvalidArgument(Concat("pupil samples = ", samples, ": must be >= 16"));
  return Grid::Square(samples, beam_diameter / (samples - 4));
}

}  // namespace nlcs
