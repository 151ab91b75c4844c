# What `cmake --install` puts on the box, and so what the Debian package holds (debian/rules
# installs through here): the binaries, the factory config in /etc/ostd, the shipped
# calibration and example case in /usr/share/ostd, and the systemd, sysusers, tmpfiles and
# udev files. tests/service/ boots these same files under a real systemd.
include(GNUInstallDirs)

install(TARGETS ostd ostdctl RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The box's paths are absolute, not under CMAKE_INSTALL_PREFIX: the unit, the tmpfiles and
# the factory config name them, and the package installs with prefix /usr.
# The factory config is the development one with the box's paths: the calibration in the
# state directory (the store writes there), the example case in /usr/share/ostd.
file(READ ${PROJECT_SOURCE_DIR}/config/ostd.toml OSTD_BOX_CONFIG)
string(REPLACE "calibration = \"calibration/paper-device.yaml\""
       "calibration = \"/var/lib/ostd/calibration/device.yaml\"" OSTD_BOX_CONFIG "${OSTD_BOX_CONFIG}")
string(REPLACE "case = \"cases/example/case.toml\""
       "case = \"/usr/share/ostd/cases/example/case.toml\""
       OSTD_BOX_CONFIG "${OSTD_BOX_CONFIG}")
if(NOT OSTD_BOX_CONFIG MATCHES "/var/lib/ostd/calibration/device.yaml" OR
   NOT OSTD_BOX_CONFIG MATCHES "/ostd/cases/example/case.toml")
  message(FATAL_ERROR "config/ostd.toml: the calibration or case line changed; update systemd/CMakeLists.txt")
endif()
file(WRITE ${CMAKE_BINARY_DIR}/box/ostd.toml "${OSTD_BOX_CONFIG}")
install(FILES ${CMAKE_BINARY_DIR}/box/ostd.toml DESTINATION /etc/ostd)

install(FILES ${PROJECT_SOURCE_DIR}/config/calibration/paper-device.yaml
        DESTINATION ${CMAKE_INSTALL_DATADIR}/ostd/calibration)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/cases/example
        DESTINATION ${CMAKE_INSTALL_DATADIR}/ostd/cases
        FILES_MATCHING PATTERN "*.toml" PATTERN "*.ply")

# Debian 12's systemd and udev look in /lib (usrmerge makes it /usr/lib); dh_installsystemd
# and dh_installudev expect the files there.
set(OSTD_LIBDIR_SYSTEM "/lib" CACHE PATH "Where systemd and udev files go (/lib on Debian 12)")
install(FILES ostd.service DESTINATION ${OSTD_LIBDIR_SYSTEM}/systemd/system)
install(FILES ostd.sysusers DESTINATION lib/sysusers.d RENAME ostd.conf)
install(FILES ostd.tmpfiles DESTINATION lib/tmpfiles.d RENAME ostd.conf)
install(FILES 60-ostd.rules DESTINATION ${OSTD_LIBDIR_SYSTEM}/udev/rules.d)
