// How much memory a multi-plane retrieval (retrieval/solver.h) takes,
// estimated from its grid and planes before anything is built
// (core/resources.h says why).
#pragma once

#include <string_view>

#include "core/resources.h"

namespace nlcs {

// Peak memory of one retrieval on a grid x grid common grid with
// `num_planes` planes in `precision` ("double" or "float"), and of what a
// retrieve does around it: the stretched planes (double), the solver's
// prepared planes (with the likelihood misfit's counts) and five work
// fields (in `precision`), L-BFGS's history
// (`algorithm` "lbfgs": ten pairs of double vectors), and the result's
// phases, mask, unwrapping and pictures. Drivers name retrieval.grid.
ResourceEstimate EstimateRetrieval(int grid, int num_planes, std::string_view algorithm,
                                   std::string_view precision);

}  // namespace nlcs
