# io: HDF5 datasets and FITS images (the only layer that talks to HDF5 and cfitsio). Depends on scene, optics.
find_package(PNG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)  # io/json.h: the --json documents
find_package(ZLIB REQUIRED)  # CRC-32 of the poke journal's unfiltered frames
add_library(nlcs_io dataset.cc fits.cc h5.cc html.cc imat.cc json.cc png.cc pokes.cc result.cc svg_plot.cc ticks.cc verify.cc)
add_library(nlcs::io ALIAS nlcs_io)
target_link_libraries(nlcs_io PUBLIC nlcs::scene nlcs::optics nlohmann_json::nlohmann_json PRIVATE HDF5::HDF5 hdf5::hdf5_hl PNG::PNG PkgConfig::CFITSIO ZLIB::ZLIB)
