# The daemon's modules, in dependency order: each may use only the ones above it.
add_subdirectory(common)       # errors, clock
add_subdirectory(model)        # the paper's equations (Eigen only)
add_subdirectory(calibration)  # calibration files ↔ model::Calibration
add_subdirectory(config)       # TOML config and case files → plain structs
add_subdirectory(guidance)     # the drill against the plan: figures, nerve alarm, final hole
add_subdirectory(volume)       # CT and MR scans: DICOM series, NIfTI
add_subdirectory(capture)      # frame sources: v4l2, images, video, sim
add_subdirectory(tracking)     # ArUco detection and marker pose
add_subdirectory(exposure)     # ostd's exposure loop, measured on the marker
add_subdirectory(controls)     # GPIO buttons and the brightness
add_subdirectory(service)      # sd_notify and the journal's fields
add_subdirectory(control)      # the control socket and ostdctl
add_subdirectory(push)         # bundles and releases for ostd push
add_subdirectory(recalibration)  # the guided SPAAM recalibration with the buttons
add_subdirectory(sessions)     # training sessions recorded, read back
if(OSTD_BENCH)
  add_subdirectory(bench)      # the accuracy experiment and the tracking benchmark
endif()
add_subdirectory(runtime)      # session, devices, frame loop, watcher, service
add_subdirectory(commands)     # the command line and the ostd binary
