include(${CMAKE_CURRENT_LIST_DIR}/cli_util.cmake)

# A bad command line: exit status 2 and one clear line on stderr naming the problem.
function(expect_usage_error needle)
  nlcs_run(out rc err ${ARGN})
  if(NOT rc EQUAL 2)
    message(FATAL_ERROR "nlcs ${ARGN}: expected exit 2, got ${rc}; stderr: ${err}")
  endif()
  expect_one_error_line("${err}" "nlcs ${ARGN}")
  expect_contains("${err}" "${needle}" "nlcs ${ARGN}")
endfunction()

expect_usage_error("unknown command 'bogus'" bogus)
expect_usage_error("--z-mm value -5: must be > 0" channels --z-mm -5)
expect_usage_error("wavelength-nm" channels --wavelength-nm abc)
expect_usage_error("--wavelength-nm (as m) = -6.33e-07: must be finite and > 0"
                   channels --wavelength-nm -633)
expect_usage_error("focal length = 0 m: must be non-zero" channels --focal-length-mm 0)
expect_usage_error("unrecognised option '--no-such-option'" channels --no-such-option)

# nlcs calibrate: its inputs, output and fit options.
expect_usage_error("needs SCENE.toml and POKES.h5" calibrate only-one.toml)
expect_usage_error("missing -o CALIBRATED.toml" calibrate a.toml b.h5)
expect_usage_error("calibration fit.z_range = -0.001: must be > 0"
                   calibrate a.toml b.h5 -o c.toml --z-range=-1mm)
expect_usage_error("calibration fit.model_oversample = 9: must be 0..8"
                   calibrate a.toml b.h5 -o c.toml --model-oversample 9)
