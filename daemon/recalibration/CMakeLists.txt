# The guided SPAAM recalibration the buttons and `ostdctl recalibrate` start: a state
# machine fed by the frame loop, solved by the model's SPAAM, kept by the calibration store.
add_library(ostd_recalibration STATIC guided_spaam.cpp)
target_link_libraries(ostd_recalibration
  PUBLIC ostd_model ostd_calibration ostd_config ostd_controls ostd_common Eigen3::Eigen)
