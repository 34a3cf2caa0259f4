# papilio: the two commands of the README.
#   make run    install what is missing, build, and fly the default simulated monarch
#   make test   install what is missing, check the format and clang-tidy's checks (make lint), build,
#               and run the whole test suite three times: Release, ASan+UBSan, and the arm64 cross
#               build under qemu-aarch64 (each alone: make test-release, test-asan, test-arm64), and
#               the threaded parts' tests under ThreadSanitizer (make test-tsan)
#   make soak   an hour of simulated flight under random faults (SOAK_HOURS=N; SOAK_SEED=N repeats one)
#   WERROR=OFF  (any target) build without -Werror, e.g. with a newer compiler than Debian 12's
#   make package  the .deb for amd64 and arm64 (build/ and build-arm64/)
#   make fuzz     every fuzz target (fuzz/README.md) for FUZZ_SECONDS each (default 60), two at a time

SHELL := /bin/bash
.DEFAULT_GOAL := run
JOBS ?= $(shell nproc)
RUN_ARGS ?= --duration 20 --trace build/flight.csv --plot build/flight.svg
# Warnings are errors in every build the Makefile configures, as in CI: the tree builds clean with
# Debian 12's g++ 12. A newer compiler may warn where this one does not: make WERROR=OFF.
WERROR ?= ON
# make fuzz: seconds per fuzz target (make test runs each for 30).
FUZZ_SECONDS ?= 60

.PHONY: run test deps build build-asan test-release test-asan bench clean deps-arm64 build-arm64 test-arm64 package lint format
.PHONY: build-tsan test-tsan soak
.PHONY: build-fuzz fuzz install uninstall

deps:
	@scripts/install-deps.sh

build: deps
	cmake --preset release -DPAPILIO_WERROR=$(WERROR)
	cmake --build --preset release -j $(JOBS)

build-asan: deps
	cmake --preset asan -DPAPILIO_WERROR=$(WERROR)
	cmake --build --preset asan -j $(JOBS)

run: build
	build/bin/papilio run $(RUN_ARGS)

test-release: build
	ctest --preset release

test-asan: build-asan
	ctest --preset asan

# ThreadSanitizer over the test programs that start threads (the tsan presets say which, and why).
build-tsan: deps
	cmake --preset tsan -DPAPILIO_WERROR=$(WERROR)
	cmake --build --preset tsan -j $(JOBS)

test-tsan: build-tsan
	ctest --preset tsan

# The soak (tests/soak/README.md) for an hour of simulated flight or more; make test flies three minutes of it.
SOAK_HOURS ?= 1
soak: build
	SOAK_HOURS=$(SOAK_HOURS) build/bin/soak_tests --gtest_filter='Soak.*'

# arm64 (Raspberry Pi OS bookworm): Debian's cross compiler, the tests under qemu-aarch64.
deps-arm64:
	@scripts/install-deps.sh arm64

build-arm64: deps-arm64
	cmake --preset arm64 -DPAPILIO_WERROR=$(WERROR)
	cmake --build --preset arm64 -j $(JOBS)

# Under qemu the long simulations fly a share of their time (tests/support/slow_builds.hpp).
test-arm64: build-arm64
	ctest --preset arm64

package: build build-arm64
	cmake --build --preset release --target package
	cmake --build --preset arm64 --target package

# The format (scripts/check-format.sh: clang-format and .editorconfig's basics, seconds) and
# clang-tidy over papilio's own sources (the tests' too with TIDY_ALL=1): a compile database without
# the unity build, configured only (build-tidy/), nothing built.
lint: deps
	scripts/check-format.sh
	mkdir -p build-tidy && cmake --preset release -DCMAKE_UNITY_BUILD=OFF -DPAPILIO_WERROR=OFF -B build-tidy \
	  > build-tidy/configure.log || { cat build-tidy/configure.log; exit 1; }
	scripts/run-clang-tidy.sh -j $(JOBS) -p build-tidy $(if $(TIDY_ALL),,$$(git ls-files '*.cpp' | grep -v '^tests/'))

# Reformats the C++ files that drift from .clang-format.
format:
	scripts/check-format.sh --fix

# libFuzzer (clang++-14, ASan+UBSan): the fuzz targets, built in build-fuzz/ and run for a bounded
# time each into a scratch corpus (fuzz/run.sh); any crash, leak or timeout fails it.
build-fuzz: deps
	cmake --preset fuzz -DPAPILIO_WERROR=$(WERROR)
	cmake --build --preset fuzz -j $(JOBS)

fuzz: build-fuzz
	fuzz/run.sh $(FUZZ_SECONDS)

test: lint test-release test-asan test-tsan test-arm64
	$(MAKE) fuzz FUZZ_SECONDS=10

bench: build
	build/bin/flight_bench
	build/bin/flock_bench --benchmark_repetitions=3
	build/bin/control_bench
	build/bin/modbus_bench
	benchmarks/latency_vs_cyclictest.sh 10 build/bin/papilio

# papilio on PATH from a build: `make build && sudo make install` (the binary only; the .deb adds
# the service, its user, the udev rules, the docs and the man pages: docs/deploy.md).
PREFIX ?= /usr/local
install:
	@test -x build/bin/papilio || { echo "make install: no build/bin/papilio. Fix: make build first (as yourself), then sudo make install"; exit 1; }
	install -D -m 0755 build/bin/papilio $(DESTDIR)$(PREFIX)/bin/papilio

uninstall:
	rm -f $(DESTDIR)$(PREFIX)/bin/papilio

clean:
	rm -rf build build-asan build-arm64 build-tidy build-tsan build-fuzz
