// What a scene's detector implies for its counts: ADU <-> electrons, the
// dark signal, the level at which a pixel saturates, and how a channel's ROI
// is cut from (or pasted into) a whole detector frame. The simulator's
// camera (sim/detector.h), the dataset and poke readers (io/), the sensor
// (sensor/sensor.h) and the calibration all use these, so a count means the
// same thing everywhere.
//
// The dark signal of one exposure (electrons per pixel) is
// DetectorConfig::DarkElectrons (scene/scene.h).
//
// Conventions: a frame is row-major, ny rows x nx columns, row y = detector
// row y; an ROI's pixel (i, j) (row, column) is detector pixel (roi.y + i,
// roi.x + j); ROI pixels off the chip read 0 and are dropped when pasted.
#pragma once

#include <cstddef>

#include "optics/grid.h"
#include "scene/layout.h"
#include "scene/scene.h"

namespace nlcs {

// Counts -> electrons above the zero level `zero_adu` (the bias, or a dark
// frame's value, which holds bias and dark signal): (adu - zero) x gain,
// gain in electrons per ADU.
inline double AduToElectrons(double adu, double zero_adu, double gain) {
  return (adu - zero_adu) * gain;
}
// The same for a whole image, with one zero level or a dark frame of the
// same shape. Throws InvalidArgument for a dark frame of another shape.
RealArray<double> AduToElectrons(const RealArray<double>& adu, double zero_adu, double gain);
RealArray<double> AduToElectrons(const RealArray<double>& adu, const RealArray<double>& dark_adu,
                                 double gain);
// Electrons -> counts (unrounded, unclipped): electrons / gain + bias.
inline double ElectronsToAdu(double electrons, const DetectorConfig& detector) {
  return electrons / detector.gain + detector.bias;
}

// Electrons from the dark level to saturation: the full well, or the top ADU
// code above the bias, whichever comes first (the scene checks it leaves room
// for a signal).
double SignalRangeElectrons(const DetectorConfig& detector);
// Electrons above the dark signal at which a pixel carries no shape
// information: the full well, or the top ADU code, whichever comes first,
// less the dark signal and half an ADU (noiseless frames are clipped there
// too, so a clipped pixel is flagged even without rounding).
double SaturationElectrons(const DetectorConfig& detector);

// ROI `roi` of a detector frame (row-major, nx x ny): out[i roi.size + j] =
// frame[(roi.y + i) nx + roi.x + j], 0 off the chip. `out` holds roi.size^2
// values.
template <typename In, typename Out>
void CutRoi(const In* frame, int nx, int ny, const Roi& roi, Out* out) {
  for (int i = 0; i < roi.size; ++i) {
    const int y = roi.y + i;
    Out* row = out + static_cast<std::ptrdiff_t>(i) * roi.size;
    for (int j = 0; j < roi.size; ++j) {
      const int x = roi.x + j;
      row[j] = (y >= 0 && y < ny && x >= 0 && x < nx)
                   ? static_cast<Out>(frame[static_cast<std::ptrdiff_t>(y) * nx + x])
                   : Out(0);
    }
  }
}
// The same from an image (rows = detector rows): a roi.size^2 image.
RealArray<double> CutRoi(const RealArray<double>& frame, const Roi& roi);
// Adds `image` (roi.size^2, an ROI's pixels) into `frame` at `roi`, dropping
// pixels off the chip. Throws InvalidArgument for an image of another size.
void PasteRoi(const RealArray<double>& image, const Roi& roi, RealArray<double>* frame);

}  // namespace nlcs
