// Quantities with units (scene/units.h): ParseQuantity for every dimension,
// and the promise that FormatQuantity's text parses back to the same double.
// The input is the quantity's text ("300 mm", "1e-3", " +2 deg ").
#include <cmath>
#include <cstring>
#include <string>

#include "fuzz/fuzz_util.h"
#include "scene/units.h"

using namespace nlcs;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  for (const Dimension d : {Dimension::kLength, Dimension::kAngle, Dimension::kTime,
                            Dimension::kSpeed, Dimension::kFrequency, Dimension::kDimensionless}) {
    if (std::strlen(DimensionName(d)) == 0 || UnitList(d).empty())
      fuzz::Finding("a dimension has no name");
    double value = 0.0;
    if (!fuzz::Guard([&] { value = ParseQuantity(text, d); })) continue;
    if (!std::isfinite(value)) {
      fuzz::Finding("ParseQuantity returned a non-finite value for '" + std::string(text) + "'");
    }
    // Written in SI with its unit, the value reads back exactly.
    const std::string formatted = FormatQuantity(value, d);
    double again = 0.0;
    try {
      again = ParseQuantity(formatted, d);
    } catch (const InputError& e) {
      fuzz::Finding("FormatQuantity gave '" + formatted + "', which does not parse: " + e.what());
    }
    if (again != value && !(value == 0.0 && again == 0.0)) {
      fuzz::Finding("'" + formatted + "' reads back as another value");
    }
    if (*SiUnit(d) != '\0' && formatted.find(SiUnit(d)) == std::string::npos) {
      fuzz::Finding("FormatQuantity gave '" + formatted + "' without the SI unit");
    }
  }
  return 0;
}
