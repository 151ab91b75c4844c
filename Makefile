# The front door: every task a person runs on a development machine starts here.
# `make run` and `make test` install what they need first, so each works as the first
# command typed on a fresh Debian 12 machine.

BUILD     ?= build
BUILD_TYPE ?= RelWithDebInfo
JOBS      ?= $(shell nproc)
FRAMES    ?=
CONFIG    ?= config/ostd.toml
PNG       ?= $(BUILD)/ostd-display.png
OSTD      := $(BUILD)/bin/ostd

# Debian 12 packages for building, testing and running on a development machine.
# Why each library is there is written in the README ("Dependencies").
DEPS := build-essential cmake ninja-build pkg-config \
        libeigen3-dev libopencv-dev libopencv-contrib-dev \
        libtomlplusplus-dev nlohmann-json3-dev libcli11-dev libassimp-dev libapriltag-dev \
        libegl-dev libgles-dev libegl-mesa0 libgl1-mesa-dri \
        libgdcm-dev libniftiio-dev libznz-dev zlib1g-dev python3-pydicom python3-numpy \
        python3-nibabel \
        libgtest-dev libgmock-dev libbenchmark-dev \
        clang-format clang-tidy cppcheck opencv-doc \
        libsystemd-dev libarchive-dev systemd-container openssh-server openssh-client \
        debhelper lintian fakeroot

.PHONY: all build deps test run bench lint format clean deb

all: build

# Installs only what is missing; quiet and quick when everything is there.
deps:
	@missing=$$(for p in $(DEPS); do \
	    dpkg-query -W -f='$${db:Status-Status}\n' $$p 2>/dev/null | grep -qx installed || echo $$p; \
	  done); \
	if [ -n "$$missing" ]; then \
	  echo "make deps: installing $$missing"; \
	  if [ "$$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi; \
	  $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -q && \
	  $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $$missing; \
	fi

$(BUILD)/build.ninja:
	cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE)

build: $(BUILD)/build.ninja
	cmake --build $(BUILD) -j $(JOBS)

test: deps
	$(MAKE) --no-print-directory build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

# The daemon on the simulated headset with the offscreen display: prints its status
# line every second and leaves the microdisplay picture in $(PNG).
run: deps
	$(MAKE) --no-print-directory build
	$(OSTD) run --config $(CONFIG) $(if $(FRAMES),--frames $(FRAMES)) --png $(PNG)
	@echo "make run: the microdisplay picture is $(PNG)"

bench: deps
	$(MAKE) --no-print-directory build
	$(BUILD)/bin/bench_pipeline
	$(OSTD) bench accuracy --config $(CONFIG) --plot $(BUILD)/accuracy.png
	$(OSTD) bench accuracy --config $(CONFIG) --case config/cases/example/board.toml --plot $(BUILD)/accuracy-board.png
	$(OSTD) bench tracking --config $(CONFIG)
	$(OSTD) bench soak --config $(CONFIG) --frames 3000

# The Debian package, built by dpkg-buildpackage from a copy of the work tree's files (tracked and new, not ignored) (so that
# nothing is written beside the work tree), then checked by tests/package/check-deb.sh.
DEB_DIR := $(BUILD)/deb
deb: deps
	rm -rf $(DEB_DIR) && mkdir -p $(DEB_DIR)/ostd
	git ls-files -z --cached --others --exclude-standard | xargs -0 cp --parents -t $(DEB_DIR)/ostd
	cd $(DEB_DIR)/ostd && dpkg-buildpackage -b -us -uc -j$(JOBS) >../build.log 2>&1 || \
	  { tail -40 ../build.log; exit 1; }
	tests/package/check-deb.sh $$(ls $(DEB_DIR)/ostd_*.deb)
	@echo "make deb: $$(ls $(DEB_DIR)/ostd_*.deb)"

lint: deps $(BUILD)/build.ninja
	@files=$$(git ls-files '*.cpp' '*.hpp'); \
	clang-format --dry-run --Werror $$files && \
	clang-tidy -p $(BUILD) --quiet $$(git ls-files '*.cpp') && \
	cppcheck --error-exitcode=1 --enable=warning,performance,portability --inline-suppr --library=googletest \
	  --suppress=missingIncludeSystem --std=c++20 --language=c++ -q -I . $$files

format:
	clang-format -i $$(git ls-files '*.cpp' '*.hpp')

clean:
	rm -rf $(BUILD)
