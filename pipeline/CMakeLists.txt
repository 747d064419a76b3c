# pipeline: scene -> dataset, dataset or FITS frames -> result, for the CLI. Depends on
# sensor (the measurement model), sim, io, scene.
add_library(nlcs_pipeline bound.cc report.cc retrieve.cc simulate.cc)
add_library(nlcs::pipeline ALIAS nlcs_pipeline)
target_link_libraries(nlcs_pipeline PUBLIC nlcs::sensor nlcs::retrieval nlcs::io nlcs::sim nlcs::scene)
