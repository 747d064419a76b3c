#include "scene/detector.h"

#include <algorithm>

#include "core/error.h"

namespace nlcs {

RealArray<double> AduToElectrons(const RealArray<double>& adu, double zero_adu, double gain) {
  return adu.unaryExpr([=](double v) { return AduToElectrons(v, zero_adu, gain); });
}

RealArray<double> AduToElectrons(const RealArray<double>& adu, const RealArray<double>& dark_adu,
                                 double gain) {
  if (adu.rows() != dark_adu.rows() || adu.cols() != dark_adu.cols()) {
    throw InvalidArgument(Concat("dark frame: ", dark_adu.cols(), "x", dark_adu.rows(),
                                 " pixels, the frame ", adu.cols(), "x", adu.rows()));
  }
  return adu.binaryExpr(dark_adu, [=](double v, double d) { return AduToElectrons(v, d, gain); });
}

double SignalRangeElectrons(const DetectorConfig& det) {
  return std::min(det.full_well, AduToElectrons(det.MaxAdu(), det.bias, det.gain)) - det.DarkElectrons();
}

double SaturationElectrons(const DetectorConfig& det) { return SignalRangeElectrons(det) - 0.5 * det.gain; }

RealArray<double> CutRoi(const RealArray<double>& frame, const Roi& roi) {
  RealArray<double> out(roi.size, roi.size);
  CutRoi(frame.data(), static_cast<int>(frame.cols()), static_cast<int>(frame.rows()), roi, out.data());
  return out;
}

void PasteRoi(const RealArray<double>& image, const Roi& roi, RealArray<double>* frame) {
  NLCS_CHECK(frame != nullptr, "PasteRoi needs a frame");
  if (image.rows() != roi.size || image.cols() != roi.size) {
    throw InvalidArgument(Concat("ROI image: ", image.cols(), "x", image.rows(), " pixels, the ROI ",
                                 roi.size, "x", roi.size));
  }
  for (int i = 0; i < roi.size; ++i) {
    const int y = roi.y + i;
    if (y < 0 || y >= frame->rows()) continue;
    for (int j = 0; j < roi.size; ++j) {
      const int x = roi.x + j;
      if (x >= 0 && x < frame->cols()) (*frame)(y, x) += image(i, j);
    }
  }
}

}  // namespace nlcs
